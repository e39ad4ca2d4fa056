//! `plant-sim jitter`: wake-up lateness, IPC round trip and controller
//! compute time, measured the way the real-time community measures them,
//! side by side with socket baselines, on this machine.
//!
//! ## What runs
//! One phase per transport, each `--duration-s` long, in this order:
//!
//! | phase | loop | peer |
//! |---|---|---|
//! | `empty_loop` | the absolute-grid wake-up alone (the cyclictest floor) | — |
//! | `iceoryx2_busy` | the real-time plant loop over iceoryx2, busy-polling | `controller run --wait busy` |
//! | `iceoryx2_event` | the same loop, woken by iceoryx2 event notifications | `controller run --wait event` |
//! | `udp` | the same loop, the same frames byte-encoded over UDP loopback | `controller run --transport udp` |
//! | `uds` | the same, over a Unix domain datagram socket | `controller run --transport uds` |
//! | `zenoh` | the same, over Zenoh (TCP; `--bind-host` and a `--controller-bin` on another host measure a real network) | `controller run --transport zenoh` |
//!
//! The peer is always the real `controller` binary running the real
//! controller step ([`controller::respond`]) timed the same way
//! (`compute_ns` around the step, inside the controller process).
//!
//! ## The loop (one cycle `k`)
//! Every phase with a peer is `hil --mode realtime`: the closed loop of
//! [`sim::run`] over the seam's [`Remote`] link, with `hil`'s miss policy
//! (`--hold-misses`) — no second loop. The statistics are read from its
//! samples (the CSV's `link`, `release_lateness_us`, `round_trip_us`):
//! 1. Sleep to the planned release `t0 + k·P` on the absolute grid
//!    (`clock_nanosleep(TIMER_ABSTIME)`, optionally finished by a spin of
//!    `--spin-us`); **lateness** = actual wake − planned release.
//! 2. Stamp the state frame with `CLOCK_MONOTONIC` (`sent_ns`), publish it.
//! 3. Wait for the command for `k`; the command echoes `sent_ns`, so
//!    **round trip** = receive time − echoed stamp. The **deadline** of
//!    sample `k` is its planned release plus `--deadline-us`: a command
//!    after it — a late wake-up included — is a **deadline miss**, and the
//!    plant holds the last command (then zero thrust, the failsafe). The
//!    plant keeps listening until 100 µs (plus the spin) before the next
//!    release, so a late command is still timed (**late**); one later
//!    still is timed when a later cycle sees it (an upper bound, also
//!    **late**), and one never seen is **lost**. So
//!    `round_trip.count + lost = cycles` and
//!    `no_command_by_deadline = deadline_misses = late + lost`.
//! 4. Integrate the plant (RK4) over the period; an **overrun** is a cycle
//!    whose work ran past the next planned release.
//!
//! The empty loop runs the same closed loop with pacing alone (no peer, no
//! controller): its misses are wake-ups past the deadline.
//!
//! Nothing on this path allocates except iceoryx2's `loan_uninit` (one
//! allocation per sample, see `tests/alloc.rs`). The histograms are
//! HdrHistogram (3 significant digits, preallocated) plus exact min/max.
#![allow(unsafe_code)]

use crate::cpu::{affinity, online_cpus, set_affinity};
use crate::remote::{Mode, Options, Remote, Spawned};
use crate::scenario::Scenario;
use crate::sim::{self, ExchangeTiming};
use hdrhistogram::Histogram;
use link::factory::{free_tcp_port, PlantSpec, Transport};
use link::rt::{now_ns, wait_until_ns};
use link::{PlantPort, Wait};
use serde_json::{json, Map, Value};
use shared::frame::{CommandFrame, StateFrame};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{ExitCode, ExitStatus};
use std::time::Duration;

/// Options of `plant-sim jitter`.
#[derive(clap::Args, Debug, Clone)]
pub struct JitterArgs {
    /// Loop period (µs).
    #[arg(long, default_value_t = 1000)]
    pub period_us: u64,
    /// Measured time per transport (s); the empty loop gets the same.
    #[arg(long, default_value_t = 10.0)]
    pub duration_s: f64,
    /// iceoryx2 wake-up to measure: busy | event | both.
    #[arg(long, default_value = "both", value_parser = ["busy", "event", "both"])]
    pub wait: String,
    /// Wake-up of the UDP/UDS baselines on both sides: event (ppoll) | busy (spin on the socket).
    #[arg(long, default_value = "event", value_parser = ["event", "busy"])]
    pub socket_wait: String,
    /// Skip the UDP, Unix-socket and Zenoh baselines.
    #[arg(long)]
    pub no_baselines: bool,
    /// UDP and Zenoh phases: the plant's address (default 127.0.0.1; e.g. a veth end, with a
    /// --controller-bin that runs the controller on the other host).
    #[arg(long, default_value = "127.0.0.1")]
    pub bind_host: String,
    /// Pin the plant loop to this CPU (0 ≤ N < 1024).
    #[arg(long, value_parser = crate::cpu::parse_cpu)]
    pub cpu: Option<usize>,
    /// Pin the controller process to this CPU (0 ≤ N < 1024; default: any CPU).
    #[arg(long, value_parser = crate::cpu::parse_cpu)]
    pub peer_cpu: Option<usize>,
    /// Run the controller processes under SCHED_FIFO at this priority (default: SCHED_OTHER).
    #[arg(long)]
    pub peer_fifo: Option<i32>,
    /// Run the plant loop under SCHED_FIFO at this priority (1–99), if permitted.
    #[arg(long)]
    pub fifo: Option<i32>,
    /// Lock the plant's memory (mlockall MCL_CURRENT|MCL_FUTURE).
    #[arg(long)]
    pub mlock: bool,
    /// Set the plant thread's timer slack (ns; the kernel default is 50 000).
    #[arg(long)]
    pub timer_slack_ns: Option<u64>,
    /// Sleep to the release minus this, then spin to it (µs; 0 = pure clock_nanosleep, as cyclictest).
    #[arg(long, default_value_t = 0)]
    pub spin_us: u64,
    /// A cycle must complete within this time after its planned release (µs; default half the period).
    #[arg(long)]
    pub deadline_us: Option<u64>,
    /// Hold the last command for this many consecutive misses, then zero thrust (as `hil --hold-misses`).
    #[arg(long, default_value_t = sim::MissPolicy::default().hold_misses)]
    pub hold_misses: u32,
    /// Cycles run before measuring, per phase (not counted).
    #[arg(long, default_value_t = 200)]
    pub warmup_cycles: u64,
    /// Scenario the plant and controller run (case1 | case2 | case3 | PATH); its period is replaced by --period-us.
    #[arg(long, default_value = "case1")]
    pub scenario: String,
    /// Controller precision.
    #[arg(long, default_value = "f64", value_parser = ["f64", "f32"])]
    pub precision: String,
    /// The controller binary (default: `controller` next to this executable).
    #[arg(long)]
    pub controller_bin: Option<PathBuf>,
    /// Print exactly one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Write DIR/jitter.json (with histograms), DIR/jitter.png, DIR/table.txt.
    #[arg(long, default_value = "out/jitter")]
    pub out: PathBuf,
}

/// A measured phase over a transport of the factory, with a wake-up mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Phase {
    /// The transport ([`link::factory::Transport`]).
    pub transport: Transport,
    /// Its wake-up mode.
    pub wait: Wait,
}

impl Phase {
    /// The JSON key: `iceoryx2_busy` / `iceoryx2_event` (both modes are
    /// measured), else the transport's id.
    pub fn key(self) -> &'static str {
        match (self.transport, self.wait) {
            (Transport::Iceoryx2, Wait::Busy) => "iceoryx2_busy",
            (Transport::Iceoryx2, Wait::Event) => "iceoryx2_event",
            (t, _) => t.id(),
        }
    }
}

/// Every phase key, in run order.
pub const KEYS: [&str; 6] = ["empty_loop", "iceoryx2_busy", "iceoryx2_event", "udp", "uds", "zenoh"];

// ---------------------------------------------------------------- histograms

/// A latency histogram: HdrHistogram (1 ns – 100 s, 3 significant digits,
/// allocated up front, so recording never allocates) plus exact min and max.
pub struct Hist {
    h: Histogram<u64>,
    min: u64,
    max: u64,
}

impl Default for Hist {
    fn default() -> Self {
        Self::new()
    }
}

impl Hist {
    /// An empty histogram.
    pub fn new() -> Self {
        Self { h: Histogram::new_with_bounds(1, 100_000_000_000, 3).expect("valid bounds"), min: u64::MAX, max: 0 }
    }
    /// Records one value (ns).
    #[inline]
    pub fn record(&mut self, ns: u64) {
        self.h.saturating_record(ns);
        self.min = self.min.min(ns);
        self.max = self.max.max(ns);
    }
    /// Samples recorded.
    pub fn count(&self) -> u64 {
        self.h.len()
    }
    /// Summary in µs (`None` when empty).
    pub fn summary(&self) -> Option<Summary> {
        if self.count() == 0 {
            return None;
        }
        let q = |x: f64| self.h.value_at_quantile(x).clamp(self.min, self.max) as f64 / 1e3;
        Some(Summary { min: self.min as f64 / 1e3, p50: q(0.50), p99: q(0.99), p999: q(0.999), max: self.max as f64 / 1e3, count: self.count() })
    }
    /// Counts in log-spaced bins of `per_decade` bins per decade of µs,
    /// starting at 10^`lo_exp` µs: `(lower edge µs, upper edge µs, count)`
    /// for every bin from the first to the last non-empty one.
    pub fn log_bins(&self, lo_exp: i32, per_decade: u32) -> Vec<(f64, f64, u64)> {
        let mut counts: Vec<u64> = Vec::new();
        for v in self.h.iter_recorded() {
            let us = (self.h.median_equivalent(v.value_iterated_to()) as f64 / 1e3).max(1e-12);
            let i = (((us.log10() - lo_exp as f64) * per_decade as f64).floor()).max(0.0) as usize;
            if counts.len() <= i {
                counts.resize(i + 1, 0);
            }
            counts[i] += v.count_at_value();
        }
        let edge = |i: usize| 10f64.powf(lo_exp as f64 + i as f64 / per_decade as f64);
        let first = counts.iter().position(|&c| c > 0).unwrap_or(0);
        counts.iter().enumerate().skip(first).map(|(i, &c)| (edge(i), edge(i + 1), c)).collect()
    }
}

/// min / p50 / p99 / p99.9 / max (µs) and the sample count.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Summary {
    /// Smallest value (exact).
    pub min: f64,
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Largest value (exact).
    pub max: f64,
    /// Samples.
    pub count: u64,
}

impl Summary {
    fn json(&self) -> Value {
        let r = |x: f64| (x * 1000.0).round() / 1000.0;
        json!({"min": r(self.min), "p50": r(self.p50), "p99": r(self.p99), "p999": r(self.p999), "max": r(self.max), "count": self.count})
    }
}

// ---------------------------------------------------------------- one phase

/// What one phase measured.
#[derive(Default)]
pub struct PhaseStats {
    /// Actual − planned release (ns).
    pub lateness: Hist,
    /// State stamped → matching command received (ns, plant clock).
    pub round_trip: Hist,
    /// Controller step compute time reported in each command (ns).
    pub compute: Hist,
    /// Measured cycles.
    pub cycles: u64,
    /// Cycles completed after `release + deadline`.
    pub deadline_misses: u64,
    /// Cycles completed after the next planned release.
    pub overruns: u64,
    /// Cycles whose command had not arrived by the deadline (held command applied).
    pub no_command_by_deadline: u64,
    /// Of those, commands that arrived later (their round trip is recorded as seen).
    pub late_commands: u64,
    /// Commands with a non-OK status bit (e.g. saturation), for information.
    pub flagged_commands: u64,
    /// First and last actual release of the measured cycles (ns).
    pub first_release_ns: u64,
    /// Last actual release.
    pub last_release_ns: u64,
    /// Cycles released more than one period late (the loop caught up without skipping).
    pub max_lateness_periods: f64,
}

impl PhaseStats {
    /// Commands never seen.
    pub fn lost_commands(&self, with_peer: bool) -> u64 {
        if with_peer {
            self.cycles - self.round_trip.count()
        } else {
            0
        }
    }
    /// Measured cycles / elapsed time between the first and last release.
    pub fn achieved_rate_hz(&self) -> f64 {
        if self.cycles > 1 && self.last_release_ns > self.first_release_ns {
            (self.cycles - 1) as f64 * 1e9 / (self.last_release_ns - self.first_release_ns) as f64
        } else {
            0.0
        }
    }
}

/// Loop timing parameters.
#[derive(Clone, Copy, Debug)]
struct Timing {
    period_ns: u64,
    deadline_ns: u64,
    spin_ns: u64,
    cycles: u64,
    warmup: u64,
    /// The miss policy `hil --mode realtime` applies (`--hold-misses`).
    policy: sim::MissPolicy,
}

impl Timing {
    fn options(&self) -> Options {
        Options { mode: Mode::Realtime, period_ns: self.period_ns, deadline_ns: self.deadline_ns, peer_timeout_ns: 2_000_000_000, spin_ns: self.spin_ns }
    }
}

/// The empty loop's link: the same absolute-grid pacing as [`Remote`] in
/// real time and no peer; a wake-up past the deadline is a miss, like a
/// command past it.
struct Pacer {
    t0_ns: u64,
    t: Timing,
    timing: ExchangeTiming,
}

impl sim::Link for Pacer {
    fn exchange(&mut self, st: &StateFrame) -> Result<Option<CommandFrame>, sim::LinkError> {
        let release = self.t0_ns + st.seq * self.t.period_ns;
        wait_until_ns(release, self.t.spin_ns);
        let late = now_ns() as i64 - release as i64;
        self.timing = ExchangeTiming { release_lateness_us: Some(late as f64 / 1e3), ..Default::default() };
        Ok((late <= self.t.deadline_ns as i64).then(|| CommandFrame { seq: st.seq, ..Default::default() }))
    }
    fn timing(&self) -> ExchangeTiming {
        self.timing
    }
}

/// Collects a phase's statistics from the closed loop's samples, skipping
/// the warm-up cycles.
struct Collector {
    t0_ns: u64,
    t: Timing,
    ps: PhaseStats,
}

impl sim::Hooks for Collector {
    fn before_sample(&mut self, k: u64) {
        // Sample k−1's work (exchange, plant step, logging) ran past k's release.
        if k > self.t.warmup && now_ns() > self.t0_ns + k * self.t.period_ns {
            self.ps.overruns += 1;
        }
    }
    fn sample(&mut self, s: &sim::Sample) -> std::io::Result<()> {
        if s.k < self.t.warmup {
            return Ok(());
        }
        let ps = &mut self.ps;
        let late_ns = (s.timing.release_lateness_us.unwrap_or(0.0) * 1e3).max(0.0) as u64;
        ps.lateness.record(late_ns);
        ps.max_lateness_periods = ps.max_lateness_periods.max(late_ns as f64 / self.t.period_ns as f64);
        let woke = self.t0_ns + s.k * self.t.period_ns + late_ns;
        if ps.cycles == 0 {
            ps.first_release_ns = woke;
        }
        ps.last_release_ns = woke;
        ps.cycles += 1;
        if let Some(rt) = s.timing.round_trip_us {
            ps.round_trip.record((rt * 1e3).round() as u64);
        }
        if let Some(c) = s.timing.compute_ns {
            ps.compute.record(c);
        }
        // Commands of earlier samples, later still (timed as seen: an upper
        // bound). Each was a miss of its own sample, not yet timed.
        let n = (s.timing.earlier_seen as usize).min(sim::EARLIER);
        for e in s.timing.earlier[..n].iter().filter(|e| e.seq >= self.t.warmup) {
            ps.round_trip.record(e.round_trip_ns);
            ps.compute.record(e.compute_ns);
            ps.late_commands += 1;
        }
        match s.link {
            sim::LinkState::Fresh => {
                if s.status != 0 {
                    ps.flagged_commands += 1;
                }
            }
            _ => {
                ps.deadline_misses += 1;
                ps.no_command_by_deadline += 1;
                // Its own command came after the deadline (the sample may be
                // held or already failsafe, by the count of misses before it).
                if s.timing.late {
                    ps.late_commands += 1;
                }
            }
        }
        Ok(())
    }
}

/// One phase: `hil --mode realtime`'s closed loop ([`sim::run`]) over `link`
/// with its miss policy, the statistics taken from its samples.
fn run_phase(sc: &Scenario, t: Timing, t0_ns: u64, link: &mut dyn sim::Link) -> Result<PhaseStats, String> {
    let mut hooks = Collector { t0_ns, t, ps: PhaseStats::default() };
    let r = sim::run(sc, link, &mut hooks, t.policy, &now_ns).map_err(|e| e.to_string())?;
    if let Some((k, e)) = r.aborted {
        return Err(format!("{e} at cycle {k}"));
    }
    if let Some(d) = r.diverged {
        return Err(format!("the plant diverged: {d}"));
    }
    Ok(hooks.ps)
}

/// The empty loop: pacing alone, no peer.
fn empty_phase(a: &Ctx) -> Result<PhaseStats, String> {
    let t0_ns = now_ns() + 20_000_000;
    run_phase(&a.sc, a.t, t0_ns, &mut Pacer { t0_ns, t: a.t, timing: ExchangeTiming::default() })
}

// ---------------------------------------------------------------- peers

/// The phases of a run, in order (`None`: the empty loop): iceoryx2 in the
/// wake-up modes `wait` asks for (`busy`, `event`, else both), then, with
/// `baselines`, every other transport the factory opens by itself, waiting
/// with `socket_wait`.
pub fn plan(wait: &str, baselines: bool, socket_wait: Wait) -> Vec<Option<Phase>> {
    let mut plan: Vec<Option<Phase>> = vec![None];
    let iox = |wait| Some(Phase { transport: Transport::Iceoryx2, wait });
    match wait {
        "busy" => plan.push(iox(Wait::Busy)),
        "event" => plan.push(iox(Wait::Event)),
        _ => plan.extend([iox(Wait::Busy), iox(Wait::Event)]),
    }
    if baselines {
        let others = Transport::ALL.into_iter().filter(|t| t.opens_alone() && *t != Transport::Iceoryx2);
        plan.extend(others.map(|transport| Some(Phase { transport, wait: socket_wait })));
    }
    plan
}

/// A phase over `ph.transport`, opened by the factory: a fresh run id, the
/// datagram and Zenoh sockets on `--bind-host`.
fn transport_phase(a: &Ctx, ph: Phase) -> Result<PhaseStats, String> {
    let mut spec = PlantSpec::new(ph.transport, link::ipc::new_run_id(), ph.wait);
    match ph.transport {
        Transport::Udp => spec.bind = Some(format!("{}:0", a.bind_host)),
        Transport::Zenoh => {
            let port = free_tcp_port(&a.bind_host).map_err(|e| format!("no free TCP port on {}: {e}", a.bind_host))?;
            spec.listen = vec![format!("tcp/{}:{port}", a.bind_host)];
        }
        _ => {}
    }
    let port = link::factory::open_plant(spec).map_err(|e| e.to_string())?;
    port_phase(a, port, ph.wait)
}

/// One measured phase over `port`: the same spawner, handshake, link and
/// miss policy as `hil --mode realtime`.
fn port_phase<P: PlantPort>(a: &Ctx, port: P, wait: Wait) -> Result<PhaseStats, String> {
    let args = crate::hil::controller_args(&port, &a.precision);
    let child = Spawned::start(&a.bin, &args)?;
    let samples = (a.t.warmup + a.t.cycles) as usize;
    let mut remote = Remote::start(port, a.t.options(), a.frame(wait), Some(child), Duration::from_secs(10), samples).map_err(|e| e.to_string())?;
    a.place_peer(remote.controller_pid());
    let t0_ns = remote.release_ns(0);
    let r = run_phase(&a.sc, a.t, t0_ns, &mut remote);
    let st = remote.finish(if r.is_err() { Duration::ZERO } else { Duration::from_secs(2) });
    check_exit(r, st)
}

fn check_exit(r: Result<PhaseStats, String>, st: Option<ExitStatus>) -> Result<PhaseStats, String> {
    match (r, st) {
        (Err(e), st) => Err(match st {
            Some(s) => format!("{e}; controller {s}"),
            None => e,
        }),
        (Ok(_), Some(s)) if !s.success() => Err(format!("the controller ended badly ({s})")),
        (Ok(p), _) => Ok(p),
    }
}

// ---------------------------------------------------------------- machine & RT setup

fn read_trim(p: &str) -> Option<String> {
    std::fs::read_to_string(p).ok().map(|s| s.trim().to_string()).filter(|s| !s.is_empty())
}

/// What the RT setup achieved (reported, never assumed).
#[derive(Debug, Default, Clone)]
struct RtState {
    fifo_requested: Option<i32>,
    fifo_error: Option<String>,
    mlock_requested: bool,
    mlock_error: Option<String>,
    cpu_requested: Option<usize>,
    cpu_error: Option<String>,
    slack_requested: Option<u64>,
    slack_error: Option<String>,
}

fn setup_rt(a: &JitterArgs) -> RtState {
    let mut s = RtState { fifo_requested: a.fifo, mlock_requested: a.mlock, cpu_requested: a.cpu, slack_requested: a.timer_slack_ns, ..Default::default() };
    if let Some(c) = a.cpu {
        if let Err(e) = set_affinity(0, &[c]) {
            s.cpu_error = Some(format!("sched_setaffinity(cpu {c}): {e}"));
        }
    }
    if a.mlock {
        // SAFETY: mlockall takes flags only.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
            s.mlock_error = Some(format!("mlockall: {}", std::io::Error::last_os_error()));
        }
    }
    if let Some(ns) = a.timer_slack_ns {
        if !link::rt::set_timer_slack_ns(ns) {
            s.slack_error = Some(format!("prctl(PR_SET_TIMERSLACK): {}", std::io::Error::last_os_error()));
        }
    }
    if let Some(prio) = a.fifo {
        let p = libc::sched_param { sched_priority: prio };
        // SCHED_RESET_ON_FORK: the controller processes we spawn start as
        // SCHED_OTHER instead of inheriting the plant's real-time policy.
        // SAFETY: a valid sched_param.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO | libc::SCHED_RESET_ON_FORK, &p) } != 0 {
            s.fifo_error = Some(format!("sched_setscheduler(SCHED_FIFO, {prio}): {}", std::io::Error::last_os_error()));
        }
    }
    s
}

fn policy_now() -> (String, i32) {
    // SAFETY: querying this process's own policy and priority.
    let (pol, prio) = unsafe {
        let pol = libc::sched_getscheduler(0);
        let mut p = libc::sched_param { sched_priority: 0 };
        libc::sched_getparam(0, &mut p);
        (pol, p.sched_priority)
    };
    let name = match pol & !libc::SCHED_RESET_ON_FORK {
        libc::SCHED_OTHER => "SCHED_OTHER",
        libc::SCHED_FIFO => "SCHED_FIFO",
        libc::SCHED_RR => "SCHED_RR",
        libc::SCHED_BATCH => "SCHED_BATCH",
        libc::SCHED_IDLE => "SCHED_IDLE",
        _ => "other",
    };
    (name.to_string(), prio)
}

fn timer_slack_now() -> Option<u64> {
    // SAFETY: PR_GET_TIMERSLACK takes no pointer and returns the value.
    let r = unsafe { libc::prctl(libc::PR_GET_TIMERSLACK, 0, 0, 0, 0) };
    (r >= 0).then_some(r as u64)
}

fn mlocked_now() -> bool {
    // VmLck in /proc/self/status: locked memory of this process.
    read_trim("/proc/self/status")
        .and_then(|s| s.lines().find(|l| l.starts_with("VmLck:")).map(|l| l.split_whitespace().nth(1).and_then(|v| v.parse::<u64>().ok()).unwrap_or(0)))
        .is_some_and(|kb| kb > 0)
}

fn uname() -> (String, String) {
    // SAFETY: zeroed utsname is valid; uname fills NUL-terminated fields.
    unsafe {
        let mut u: libc::utsname = std::mem::zeroed();
        if libc::uname(&mut u) != 0 {
            return ("unknown".into(), String::new());
        }
        let s = |f: &[libc::c_char]| std::ffi::CStr::from_ptr(f.as_ptr()).to_string_lossy().into_owned();
        (format!("{} {}", s(&u.sysname), s(&u.release)), s(&u.version))
    }
}

fn loadavg() -> Option<String> {
    read_trim("/proc/loadavg").map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
}

fn machine_json(rt: &RtState, load_start: &Option<String>) -> Value {
    let (kernel, version) = uname();
    let cpuinfo = read_trim("/proc/cpuinfo").unwrap_or_default();
    let model = cpuinfo.lines().find(|l| l.starts_with("model name")).and_then(|l| l.split_once(':')).map(|(_, v)| v.trim().to_string());
    let preempt = if read_trim("/sys/kernel/realtime").as_deref() == Some("1") || version.contains("PREEMPT_RT") {
        "PREEMPT_RT"
    } else if version.contains("PREEMPT_DYNAMIC") {
        "PREEMPT_DYNAMIC (not RT)"
    } else if version.contains("PREEMPT") {
        "PREEMPT (not RT)"
    } else {
        "none (not RT)"
    };
    let (policy, prio) = policy_now();
    let rt_in_effect = policy == "SCHED_FIFO" || policy == "SCHED_RR";
    let rt_note = match (rt.fifo_requested, &rt.fifo_error) {
        (None, _) => "not requested (pass --fifo PRIO)".to_string(),
        (Some(_), Some(e)) => format!("requested but NOT in effect: {e}"),
        (Some(p), None) => format!("SCHED_FIFO priority {p} on the plant loop"),
    };
    json!({
        "kernel": kernel,
        "kernel_version": version,
        "preemption": preempt,
        "cpu_model": model,
        "cpus_online": online_cpus().len(),
        "governor": read_trim("/sys/devices/system/cpu/cpu0/cpufreq/scaling_governor"),
        "clocksource": read_trim("/sys/devices/system/clocksource/clocksource0/current_clocksource"),
        "isolated_cpus": read_trim("/sys/devices/system/cpu/isolated"),
        "sched_rt_runtime_us": read_trim("/proc/sys/kernel/sched_rt_runtime_us").and_then(|s| s.parse::<i64>().ok()),
        "rt_scheduling_in_effect": rt_in_effect,
        "scheduler": format!("{policy} {prio}"),
        "rt_scheduling": rt_note,
        "mlock_in_effect": mlocked_now(),
        "mlock": match (rt.mlock_requested, &rt.mlock_error) { (false, _) => "not requested".to_string(), (true, Some(e)) => format!("requested but failed: {e}"), (true, None) => "mlockall(MCL_CURRENT|MCL_FUTURE)".to_string() },
        "timer_slack_ns": timer_slack_now(),
        "timer_slack": match (rt.slack_requested, &rt.slack_error) { (None, _) => "kernel default".to_string(), (Some(n), None) => format!("set to {n} ns"), (Some(n), Some(e)) => format!("{n} ns requested but failed: {e}") },
        "plant_cpu_affinity": affinity(),
        "cpu_pinning": match (rt.cpu_requested, &rt.cpu_error) { (None, _) => "none".to_string(), (Some(c), None) => format!("plant on CPU {c}"), (Some(_), Some(e)) => format!("failed: {e}") },
        "load_average_start": load_start,
        "load_average_end": loadavg(),
    })
}

// ---------------------------------------------------------------- the command

struct Ctx {
    sc: Scenario,
    t: Timing,
    bin: PathBuf,
    precision: String,
    socket_wait: Wait,
    bind_host: String,
    peer_cpu: Option<usize>,
    peer_fifo: Option<i32>,
    plant_pinned: bool,
    nonce_base: u64,
    peer_errors: std::cell::RefCell<Vec<String>>,
}

impl Ctx {
    /// The configuration both sides agree on (wake-up mode and precision included).
    fn frame(&self, wait: Wait) -> shared::frame::ConfigFrame {
        let mut f = self.sc.controller_config().to_frame(self.nonce_base ^ now_ns());
        f.wait = wait.code();
        f.precision = shared::frame::precision::from_id(&self.precision).unwrap_or(shared::frame::precision::F64);
        f.seal()
    }
    /// Places the controller: on `--peer-cpu`, else on any CPU (it would
    /// otherwise inherit the plant's `--cpu` pinning).
    fn place_peer(&self, pid: u32) {
        let r = match self.peer_cpu {
            Some(c) => set_affinity(pid as i32, &[c]),
            None if self.plant_pinned => set_affinity(pid as i32, &online_cpus()),
            None => Ok(()),
        };
        if let Err(e) = r {
            eprintln!("jitter: warning: cannot set the controller's CPU affinity: {e}");
            self.peer_errors.borrow_mut().push(format!("affinity: {e}"));
        }
        if let Some(prio) = self.peer_fifo {
            let p = libc::sched_param { sched_priority: prio };
            // SAFETY: a valid sched_param for another process of ours.
            if unsafe { libc::sched_setscheduler(pid as i32, libc::SCHED_FIFO, &p) } != 0 {
                let e = std::io::Error::last_os_error();
                eprintln!("jitter: NOT in effect: controller SCHED_FIFO {prio}: {e}");
                self.peer_errors.borrow_mut().push(format!("SCHED_FIFO {prio}: {e}"));
            }
        }
    }
}

/// The scenario with its control period replaced by the loop period (plant
/// steps of at most 1 ms) and the duration by the phase length.
fn scenario_for(name: &str, period_ns: u64, cycles: u64) -> Result<(Scenario, u64), String> {
    // `cycles` includes the warm-up: the closed loop runs them all.
    let mut sc = Scenario::load(name).map_err(|e| e.to_string())?;
    let h = period_ns as f64 * 1e-9;
    let sub = period_ns.div_ceil(1_000_000).max(1);
    sc.control_period_s = h;
    sc.plant_step_s = h / sub as f64;
    sc.duration_s = h * cycles as f64;
    sc.controller_config().validate().map_err(|e| format!("the controller configuration at a {} µs period is invalid: {e}", period_ns / 1000))?;
    Ok((sc, sub))
}

/// Everything measured, keyed by phase.
pub struct Report {
    /// `(key, stats, has_peer)` for each phase run.
    pub phases: Vec<(&'static str, PhaseStats, bool)>,
    /// The JSON object `--json` prints.
    pub json: Map<String, Value>,
}

fn ratio(a: Option<Summary>, b: Option<Summary>) -> Option<(f64, f64)> {
    let (a, b) = (a?, b?);
    (a.p50 > 0.0 && a.p999 > 0.0).then(|| (b.p50 / a.p50, b.p999 / a.p999))
}

fn build_json(phases: &[(&'static str, PhaseStats, bool)], machine: Value, settings: Value) -> Map<String, Value> {
    let get = |k: &str| phases.iter().find(|(n, _, _)| *n == k);
    let mut lat = Map::new();
    let mut rtt = Map::new();
    let mut comp = Map::new();
    let per = |f: &dyn Fn(&PhaseStats, bool) -> Value, with_empty: bool| {
        let mut m = Map::new();
        for k in KEYS {
            if !with_empty && k == "empty_loop" {
                continue;
            }
            m.insert(k.into(), get(k).map(|(_, p, w)| f(p, *w)).unwrap_or(Value::Null));
        }
        Value::Object(m)
    };
    for k in KEYS {
        let p = get(k);
        lat.insert(k.into(), p.and_then(|(_, p, _)| p.lateness.summary()).map(|s| s.json()).unwrap_or(Value::Null));
        if k != "empty_loop" {
            rtt.insert(k.into(), p.and_then(|(_, p, _)| p.round_trip.summary()).map(|s| s.json()).unwrap_or(Value::Null));
            comp.insert(k.into(), p.and_then(|(_, p, _)| p.compute.summary()).map(|s| s.json()).unwrap_or(Value::Null));
        }
    }
    let mut o = Map::new();
    o.insert("loop_lateness_us".into(), Value::Object(lat));
    o.insert("round_trip_us".into(), Value::Object(rtt));
    o.insert("compute_us".into(), Value::Object(comp));
    o.insert("deadline_misses".into(), per(&|p, _| json!(p.deadline_misses), true));
    o.insert("overruns".into(), per(&|p, _| json!(p.overruns), true));
    o.insert("achieved_rate_hz".into(), per(&|p, _| json!((p.achieved_rate_hz() * 1000.0).round() / 1000.0), true));
    o.insert("cycles".into(), per(&|p, _| json!(p.cycles), true));
    o.insert("no_command_by_deadline".into(), per(&|p, _| json!(p.no_command_by_deadline), false));
    o.insert("late_commands".into(), per(&|p, _| json!(p.late_commands), false));
    o.insert("lost_commands".into(), per(&|p, w| json!(p.lost_commands(w)), false));
    o.insert("flagged_commands".into(), per(&|p, _| json!(p.flagged_commands), false));
    let rt = |k: &str| get(k).and_then(|(_, p, _)| p.round_trip.summary());
    let mut ratios = Map::new();
    for base in ["udp", "uds"] {
        for iox in ["iceoryx2_busy", "iceoryx2_event"] {
            if let Some((p50, p999)) = ratio(rt(iox), rt(base)) {
                // Unrounded: the wording is computed from these (issue 11).
                ratios.insert(format!("{base}_over_{iox}"), json!({"p50": p50, "p999": p999}));
            }
        }
    }
    o.insert("round_trip_ratios".into(), Value::Object(ratios));
    o.insert("settings".into(), settings);
    o.insert("machine".into(), machine);
    o
}

fn fmt_us(x: f64) -> String {
    if x < 10.0 {
        format!("{x:.2}")
    } else if x < 1000.0 {
        format!("{x:.1}")
    } else {
        format!("{x:.0}")
    }
}

/// The printed table.
pub fn table(r: &Report) -> String {
    let mut s = String::new();
    let o = &r.json;
    let m = &o["machine"];
    let st = &o["settings"];
    let _ = writeln!(
        s,
        "plant-sim jitter: period {} µs, {} s per transport, deadline {} µs, spin {} µs, {} wake-up for the socket baselines",
        st["period_us"],
        st["duration_s"],
        st["deadline_us"],
        st["spin_us"],
        st["socket_wait"].as_str().unwrap_or("?")
    );
    let _ = writeln!(
        s,
        "machine: {} ({}), {} × {}, governor {}, clocksource {}",
        m["kernel"].as_str().unwrap_or("?"),
        m["preemption"].as_str().unwrap_or("?"),
        m["cpus_online"],
        m["cpu_model"].as_str().unwrap_or("?"),
        m["governor"].as_str().unwrap_or("not readable"),
        m["clocksource"].as_str().unwrap_or("?")
    );
    let _ = writeln!(
        s,
        "RT: plant {} ({}), controller {}; mlock {}; timer slack {} ns; pinning {}; load average {} → {}",
        m["scheduler"].as_str().unwrap_or("?"),
        m["rt_scheduling"].as_str().unwrap_or("?"),
        st["peer_scheduler"].as_str().unwrap_or("?"),
        if m["mlock_in_effect"].as_bool() == Some(true) { "on" } else { "off" },
        m["timer_slack_ns"],
        m["cpu_pinning"].as_str().unwrap_or("?"),
        m["load_average_start"].as_str().unwrap_or("?"),
        m["load_average_end"].as_str().unwrap_or("?")
    );
    let _ = writeln!(s, "\n{:<36}{:>10}{:>10}{:>10}{:>10}{:>10}{:>10}", "µs", "min", "p50", "p99", "p99.9", "max", "count");
    for (title, key) in
        [("loop wake-up lateness", "loop_lateness_us"), ("round trip state → command", "round_trip_us"), ("controller step (in the controller)", "compute_us")]
    {
        let _ = writeln!(s, "{title}");
        for k in KEYS {
            if let Some(v) = o[key].get(k).filter(|v| !v.is_null()) {
                let f = |n: &str| fmt_us(v[n].as_f64().unwrap_or(f64::NAN));
                let _ = writeln!(
                    s,
                    "  {:<34}{:>10}{:>10}{:>10}{:>10}{:>10}{:>10}",
                    k,
                    f("min"),
                    f("p50"),
                    f("p99"),
                    f("p999"),
                    f("max"),
                    v["count"].as_u64().unwrap_or(0)
                );
            }
        }
    }
    let _ = writeln!(s, "\n{:<36}{:>10}{:>10}{:>10}{:>10}{:>10}{:>12}", "cycles", "measured", "misses", "late", "lost", "overruns", "rate (Hz)");
    for (k, p, w) in &r.phases {
        let late = if *w { p.late_commands.to_string() } else { "—".into() };
        let lost = if *w { p.lost_commands(true).to_string() } else { "—".into() };
        let _ = writeln!(s, "  {:<34}{:>10}{:>10}{:>10}{:>10}{:>10}{:>12.3}", k, p.cycles, p.deadline_misses, late, lost, p.overruns, p.achieved_rate_hz());
    }
    let _ = writeln!(
        s,
        "  (misses: no command by release + deadline, a late wake-up included, as `hil` counts them; late: it came later; lost: never seen; overruns: a cycle's work past the next release)"
    );
    let lines = ratio_lines(o);
    if !lines.is_empty() {
        let _ = writeln!(s);
        for l in lines {
            let _ = writeln!(s, "{l}");
        }
    }
    s
}

/// How iceoryx2 compares with a baseline, from the unrounded ratio
/// `baseline / iceoryx2`: above 1 iceoryx2 is that many times lower, below 1
/// it is `1/ratio` times higher; within 0.5 % they are equal.
pub fn ratio_word(ratio: f64) -> String {
    let fmt = |x: f64| if x < 10.0 { format!("{x:.2}") } else { format!("{x:.1}") };
    if !(ratio.is_finite() && ratio > 0.0) {
        "not comparable".into()
    } else if (ratio - 1.0).abs() < 0.005 {
        "equal".into()
    } else if ratio > 1.0 {
        format!("{}× lower", fmt(ratio))
    } else {
        format!("{}× higher", fmt(1.0 / ratio))
    }
}

/// The ratio sentences of the report: "iceoryx2 round trip (…) against UDP loopback: 3.10× lower at p50, 1.19× higher at p99.9".
pub fn ratio_lines(o: &Map<String, Value>) -> Vec<String> {
    let mut out = Vec::new();
    for (iox, name) in [("iceoryx2_busy", "busy-polling"), ("iceoryx2_event", "event wake-up")] {
        for (base, bname) in [("udp", "UDP loopback"), ("uds", "a Unix domain socket")] {
            if let Some(r) = o["round_trip_ratios"].get(format!("{base}_over_{iox}")) {
                let (a, b) = (r["p50"].as_f64().unwrap_or(f64::NAN), r["p999"].as_f64().unwrap_or(f64::NAN));
                out.push(format!("iceoryx2 round trip ({name}) against {bname}: {} at p50, {} at p99.9", ratio_word(a), ratio_word(b)));
            }
        }
    }
    out
}

/// Runs every phase and builds the report (no printing).
pub fn measure(a: &JitterArgs) -> Result<Report, String> {
    if a.period_us == 0 {
        return Err("--period-us: must be > 0".into());
    }
    if !(a.duration_s > 0.0 && a.duration_s.is_finite()) {
        return Err("--duration-s: must be > 0".into());
    }
    let period_ns = a.period_us * 1000;
    let deadline_ns = match a.deadline_us {
        Some(0) => return Err("--deadline-us: must be > 0".into()),
        Some(d) if d > a.period_us => return Err(format!("--deadline-us: must not exceed the period ({} µs)", a.period_us)),
        Some(d) => d * 1000,
        None => period_ns / 2,
    };
    if a.spin_us >= a.period_us {
        return Err("--spin-us: must be below the period".into());
    }
    if let Some(p) = a.fifo {
        if !(1..=99).contains(&p) {
            return Err("--fifo: priority must be 1–99".into());
        }
    }
    if let Some(p) = a.peer_fifo {
        if !(1..=99).contains(&p) {
            return Err("--peer-fifo: priority must be 1–99".into());
        }
    }
    let cycles = ((a.duration_s * 1e9) / period_ns as f64).round().max(1.0) as u64;
    let (sc, substeps) = scenario_for(&a.scenario, period_ns, cycles + a.warmup_cycles)?;
    let bin = crate::hil::controller_bin(a.controller_bin.as_deref());
    if !bin.exists() {
        return Err(format!("no controller binary at {} (build it with `cargo build --release`, or pass --controller-bin)", bin.display()));
    }
    link::rt::install_interrupt_flag();
    link::ipc::quiet_logs();
    let load_start = loadavg();
    let rt = setup_rt(a);
    for e in [&rt.cpu_error, &rt.mlock_error, &rt.slack_error, &rt.fifo_error].into_iter().flatten() {
        eprintln!("jitter: NOT in effect: {e}");
    }
    let policy = sim::MissPolicy { hold_misses: a.hold_misses };
    let t = Timing { period_ns, deadline_ns, spin_ns: a.spin_us * 1000, cycles, warmup: a.warmup_cycles, policy };
    let ctx = Ctx {
        sc,
        t,
        bin,
        precision: a.precision.clone(),
        socket_wait: Wait::from_id(&a.socket_wait).expect("clap checked"),
        bind_host: a.bind_host.clone(),
        peer_cpu: a.peer_cpu,
        peer_fifo: a.peer_fifo,
        plant_pinned: a.cpu.is_some() && rt.cpu_error.is_none(),
        nonce_base: (std::process::id() as u64) << 32,
        peer_errors: Default::default(),
    };
    let plan = plan(&a.wait, !a.no_baselines, ctx.socket_wait);
    let mut phases = Vec::new();
    for tr in plan {
        let key = tr.map(Phase::key).unwrap_or("empty_loop");
        eprintln!("jitter: {key}: {cycles} cycles at {} µs ({:.1} s)…", a.period_us, cycles as f64 * period_ns as f64 * 1e-9);
        let p = match tr {
            None => empty_phase(&ctx),
            Some(ph) => transport_phase(&ctx, ph),
        }
        .map_err(|e| format!("{key}: {e}"))?;
        phases.push((key, p, tr.is_some()));
    }
    let settings = json!({
        "period_us": a.period_us,
        "duration_s": a.duration_s,
        "cycles_per_phase": cycles,
        "warmup_cycles": a.warmup_cycles,
        "hold_misses": a.hold_misses,
        "deadline_us": deadline_ns as f64 / 1e3,
        "spin_us": a.spin_us,
        "socket_wait": ctx.socket_wait.id(),
        "scenario": ctx.sc.name,
        "method": ctx.sc.method.id(),
        "precision": a.precision,
        "plant_substeps": substeps,
        "peer_cpu": a.peer_cpu,
        "peer_scheduler": match (a.peer_fifo, ctx.peer_errors.borrow().iter().find(|e| e.starts_with("SCHED_FIFO"))) {
            (None, _) => "SCHED_OTHER".to_string(),
            (Some(p), None) => format!("SCHED_FIFO {p}"),
            (Some(_), Some(e)) => format!("SCHED_OTHER (requested {e})"),
        },
        "controller_bin": ctx.bin.display().to_string(),
        "command": std::env::args().collect::<Vec<_>>().join(" "),
    });
    let machine = machine_json(&rt, &load_start);
    let mut json = build_json(&phases, machine, settings);
    json.insert("provenance".into(), crate::report::provenance());
    Ok(Report { phases, json })
}

/// Writes `jitter.json` (the report plus log-binned histograms), `table.txt`
/// and `jitter.png` into `dir`.
pub fn write_outputs(r: &Report, dir: &Path) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let mut full = r.json.clone();
    let mut hists = Map::new();
    for (k, p, _) in &r.phases {
        let bins = |h: &Hist| json!(h.log_bins(-2, 20).iter().map(|(lo, hi, c)| json!([lo, hi, c])).collect::<Vec<_>>());
        hists.insert((*k).into(), json!({"loop_lateness": bins(&p.lateness), "round_trip": bins(&p.round_trip), "compute": bins(&p.compute)}));
    }
    full.insert("histograms".into(), json!({"bins": "[lower µs, upper µs, count], 20 log-spaced bins per decade", "phases": hists}));
    let p = dir.join("jitter.json");
    std::fs::write(&p, serde_json::to_string_pretty(&full).unwrap() + "\n").map_err(|e| format!("cannot write {}: {e}", p.display()))?;
    let p = dir.join("table.txt");
    std::fs::write(&p, table(r)).map_err(|e| format!("cannot write {}: {e}", p.display()))?;
    let p = dir.join("jitter.png");
    plot(r, &p).map_err(|e| format!("cannot draw {}: {e}", p.display()))?;
    Ok(())
}

// ---------------------------------------------------------------- the PNG

fn colour(k: &str) -> plotters::style::RGBColor {
    use plotters::style::RGBColor;
    match k {
        "empty_loop" => RGBColor(110, 110, 110),
        "iceoryx2_busy" => RGBColor(0, 114, 178),
        "iceoryx2_event" => RGBColor(0, 158, 115),
        "udp" => RGBColor(213, 94, 0),
        "zenoh" => RGBColor(230, 159, 0),
        _ => RGBColor(204, 121, 167),
    }
}

/// One histogram bin: lower edge (µs), upper edge (µs), count.
type Bin = (f64, f64, u64);

/// Three log–log histograms (lateness, round trip, compute), one line per phase.
pub fn plot(r: &Report, path: &Path) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    crate::plot::register_fonts();
    let root = BitMapBackend::new(path, (1200, 1500)).into_drawing_area();
    root.fill(&WHITE)?;
    let st = &r.json["settings"];
    let m = &r.json["machine"];
    let (title, body) = root.split_vertically(70);
    title.draw(&Text::new(
        format!(
            "plant-sim jitter — period {} µs, {} s per transport, {} × {}",
            st["period_us"],
            st["duration_s"],
            m["cpus_online"],
            m["cpu_model"].as_str().unwrap_or("?")
        ),
        (20, 10),
        ("sans-serif", 22).into_font().style(FontStyle::Bold),
    ))?;
    title.draw(&Text::new(
        format!(
            "{} · {} · {} · load {} → {}",
            m["kernel"].as_str().unwrap_or("?"),
            m["preemption"].as_str().unwrap_or("?"),
            m["scheduler"].as_str().unwrap_or("?"),
            m["load_average_start"].as_str().unwrap_or("?"),
            m["load_average_end"].as_str().unwrap_or("?")
        ),
        (20, 42),
        ("sans-serif", 16),
    ))?;
    let panels = body.split_evenly((3, 1));
    type Pick = fn(&PhaseStats) -> &Hist;
    let what: [(&str, Pick, bool); 3] = [
        ("loop wake-up lateness (actual − planned release)", |p| &p.lateness, true),
        ("round trip state → controller → command", |p| &p.round_trip, false),
        ("controller step compute time (inside the controller process)", |p| &p.compute, false),
    ];
    for (area, (name, pick, with_empty)) in panels.iter().zip(what) {
        let series: Vec<(&str, Vec<Bin>)> = r
            .phases
            .iter()
            .filter(|(k, p, _)| (with_empty || *k != "empty_loop") && pick(p).count() > 0)
            .map(|(k, p, _)| (*k, pick(p).log_bins(-2, 20)))
            .collect();
        let lo = series.iter().flat_map(|(_, b)| b.first().map(|x| x.0)).fold(f64::INFINITY, f64::min);
        let hi = series.iter().flat_map(|(_, b)| b.last().map(|x| x.1)).fold(0.0, f64::max);
        let ymax = series.iter().flat_map(|(_, b)| b.iter().map(|x| x.2)).max().unwrap_or(1) as f64;
        let (lo, hi) = if lo.is_finite() && hi > lo { (10f64.powf(lo.log10().floor()), 10f64.powf(hi.log10().ceil())) } else { (0.01, 10.0) };
        let mut chart = ChartBuilder::on(area)
            .caption(name, ("sans-serif", 20))
            .margin(14)
            .margin_right(40)
            .x_label_area_size(44)
            .y_label_area_size(70)
            .build_cartesian_2d((lo..hi).log_scale(), (0.5f64..ymax * 3.0).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("µs (log scale, 20 bins per decade)")
            .y_desc("samples per bin (log)")
            .x_label_formatter(&|x| if *x >= 1.0 { format!("{x:.0}") } else { format!("{x}") })
            .y_label_formatter(&|y| format!("{y:.0}"))
            .label_style(("sans-serif", 15))
            .draw()?;
        for (k, bins) in series {
            let c = colour(k);
            let mut pts = Vec::with_capacity(bins.len() * 2 + 2);
            pts.push((bins[0].0, 0.5));
            for (a, b, n) in &bins {
                let y = if *n == 0 { 0.5 } else { *n as f64 };
                pts.push((*a, y));
                pts.push((*b, y));
            }
            pts.push((bins[bins.len() - 1].1, 0.5));
            chart
                .draw_series(LineSeries::new(pts, c.stroke_width(2)))?
                .label(k)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(("sans-serif", 15))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
    }
    root.present()?;
    Ok(())
}

/// `plant-sim jitter`. Exit codes: 0 success, 1 a phase failed, 2 bad option.
pub fn cmd(a: &JitterArgs) -> ExitCode {
    let r = match measure(a) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            if let Some(sig) = link::rt::interrupted() {
                return ExitCode::from(link::rt::signal_exit_code(sig));
            }
            return ExitCode::from(if e.starts_with("--") { crate::exit::USAGE } else { crate::exit::FAILURE });
        }
    };
    if let Err(e) = write_outputs(&r, &a.out) {
        eprintln!("error: {e}");
        return ExitCode::from(1);
    }
    if a.json {
        println!("{}", serde_json::to_string(&r.json).unwrap());
    } else {
        print!("{}", table(&r));
        println!("\nwrote {0}/jitter.json, {0}/table.txt, {0}/jitter.png", a.out.display());
    }
    ExitCode::SUCCESS
}
