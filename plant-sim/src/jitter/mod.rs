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

mod hist;
mod machine;
mod phase;
mod plot;
mod report;

pub use hist::{Hist, Summary};
pub use phase::{plan, PhaseStats};
pub use plot::plot;
pub use report::{ratio_lines, ratio_word, table, Report};
#[allow(unused_imports)]
use {hist::*, machine::*, phase::*, plot::*, report::*};

use crate::cpu::{affinity, online_cpus, set_affinity};
use crate::remote::{Mode, Options, Remote, Spawned};
use hdrhistogram::Histogram;
use link::factory::{free_tcp_port, PlantSpec, Transport};
use link::rt::{now_ns, wait_until_ns};
use link::{PlantPort, Wait};
use serde_json::{json, Map, Value};
use shared::frame::{CommandFrame, StateFrame};
use sim::scenario::Scenario;
use sim::{self, ExchangeTiming};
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
/// steps of at most 1 ms) and the duration by the phase length — set as
/// overrides of the scenario's own keys, so it goes through exactly the
/// validation of `sim` (a value out of range is a usage error naming the
/// option, a bad file exit 6).
fn scenario_for(a: &JitterArgs, period_ns: u64, cycles: u64) -> Result<(Scenario, u64), JitterError> {
    // `cycles` includes the warm-up: the closed loop runs them all.
    let h = period_ns as f64 * 1e-9;
    let sub = period_ns.div_ceil(1_000_000).max(1);
    let p = format!("--period-us {}", a.period_us);
    let d = format!("--duration-s {} (with --warmup-cycles {})", a.duration_s, a.warmup_cycles);
    let ov = [
        ("control_period_s".to_string(), format!("{h:e}"), p.clone()),
        ("plant_step_s".to_string(), format!("{:e}", h / sub as f64), p),
        ("duration_s".to_string(), format!("{:e}", h * cycles as f64), d),
    ];
    let sc = Scenario::load_with(&a.scenario, &ov).map_err(|e| match crate::exit::of_scenario_error(&e) {
        crate::exit::USAGE => JitterError::Usage(e.to_string()),
        _ => JitterError::Rejected(e.to_string()),
    })?;
    sc.controller_config()
        .validate()
        .map_err(|e| JitterError::Usage(format!("--period-us {}: the controller configuration at this period is invalid: {e}", a.period_us)))?;
    Ok((sc, sub))
}

/// Why `jitter` measured nothing.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum JitterError {
    /// An option's value is unusable (exit 2); the message names the option.
    Usage(String),
    /// The scenario file was rejected (exit 6, as `sim`): file, line, key, reason.
    Rejected(String),
    /// Anything else (exit 1): a phase, an output.
    Failed(String),
}

impl std::fmt::Display for JitterError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            JitterError::Usage(m) | JitterError::Rejected(m) | JitterError::Failed(m) => f.write_str(m),
        }
    }
}

impl From<String> for JitterError {
    fn from(m: String) -> Self {
        JitterError::Failed(m)
    }
}

impl JitterError {
    /// The process exit code.
    pub fn code(&self) -> u8 {
        match self {
            JitterError::Usage(_) => crate::exit::USAGE,
            JitterError::Rejected(_) => crate::exit::SCENARIO_REJECTED,
            JitterError::Failed(_) => crate::exit::FAILURE,
        }
    }
}

/// The options checked, their arithmetic included (every product and sum
/// checked: an overflow is a usage error naming the option, never a wrapped
/// value or a hang), and the loop timing they give.
fn check_options(a: &JitterArgs) -> Result<Timing, JitterError> {
    let usage = |m: String| Err(JitterError::Usage(m));
    let ns = |flag: &str, us: u64| us.checked_mul(1000).ok_or_else(|| JitterError::Usage(format!("{flag} {us}: too large (overflows nanoseconds)")));
    if a.period_us == 0 {
        return usage("--period-us: must be > 0".into());
    }
    let period_ns = ns("--period-us", a.period_us)?;
    let (lo, hi) = sim::scenario::CONTROL_PERIOD_RANGE_S;
    if !((lo * 1e6).round() as u64..=(hi * 1e6).round() as u64).contains(&a.period_us) {
        return usage(format!(
            "--period-us {}: out of range ({} ≤ N ≤ {} µs, the scenario's control_period_s range)",
            a.period_us,
            (lo * 1e6).round(),
            (hi * 1e6).round()
        ));
    }
    if !(a.duration_s > 0.0 && a.duration_s.is_finite()) {
        return usage(format!("--duration-s {}: must be a finite number > 0", a.duration_s));
    }
    if a.duration_s > sim::scenario::MAX_DURATION_S {
        return usage(format!("--duration-s {}: more than {} s (the scenario's duration_s bound)", a.duration_s, sim::scenario::MAX_DURATION_S));
    }
    let deadline_ns = match a.deadline_us {
        Some(0) => return usage("--deadline-us: must be > 0".into()),
        Some(d) if d > a.period_us => return usage(format!("--deadline-us {d}: must not exceed the period ({} µs)", a.period_us)),
        Some(d) => ns("--deadline-us", d)?,
        None => period_ns / 2,
    };
    if a.spin_us >= a.period_us {
        return usage(format!("--spin-us {}: must be below the period ({} µs)", a.spin_us, a.period_us));
    }
    if let Some(s) = a.timer_slack_ns {
        if s >= period_ns {
            return usage(format!("--timer-slack-ns {s}: must be below the period ({period_ns} ns); a slack of a period or more delays every wake-up by it"));
        }
    }
    if let Some(p) = a.fifo {
        if !(1..=99).contains(&p) {
            return usage("--fifo: priority must be 1–99".into());
        }
    }
    if let Some(p) = a.peer_fifo {
        if !(1..=99).contains(&p) {
            return usage("--peer-fifo: priority must be 1–99".into());
        }
    }
    for (flag, c) in [("--cpu", a.cpu), ("--peer-cpu", a.peer_cpu)] {
        if let Some(c) = c {
            crate::cpu::check_online(flag, c).map_err(JitterError::Usage)?;
        }
    }
    // duration ≤ 3600 s and period ≥ 100 µs: at most 3.6e7 cycles, exact in f64.
    let cycles = ((a.duration_s * 1e9) / period_ns as f64).round().max(1.0) as u64;
    // Issue 20: each cycle keeps its sample until the phase ends (#27 makes the memory independent of the cycle count);
    // until then a phase holds at most MAX_SAMPLES of them, as any run of the scenario.
    let max = sim::scenario::MAX_SAMPLES;
    match cycles.checked_add(a.warmup_cycles) {
        Some(n) if n <= max => {}
        n => {
            return usage(format!(
                "--duration-s {} at --period-us {} with --warmup-cycles {}: {} cycles per phase, more than the {max} a phase may hold (shorten --duration-s, raise --period-us or lower --warmup-cycles)",
                a.duration_s,
                a.period_us,
                a.warmup_cycles,
                n.map(|n| n.to_string()).unwrap_or_else(|| "too many".into())
            ))
        }
    }
    let spin_ns = ns("--spin-us", a.spin_us)?;
    Ok(Timing { period_ns, deadline_ns, spin_ns, cycles, warmup: a.warmup_cycles, policy: sim::MissPolicy::default() })
}

/// Runs every phase and builds the report (no printing).
pub fn measure(a: &JitterArgs) -> Result<Report, JitterError> {
    let t = check_options(a)?;
    let (sc, substeps) = scenario_for(a, t.period_ns, t.cycles + t.warmup)?;
    let (period_ns, deadline_ns, cycles) = (t.period_ns, t.deadline_ns, t.cycles);
    let bin = crate::hil::controller_bin(a.controller_bin.as_deref());
    if !bin.exists() {
        return Err(JitterError::Failed(format!(
            "no controller binary at {} (build it with `cargo build --release`, or pass --controller-bin)",
            bin.display()
        )));
    }
    link::rt::install_interrupt_flag();
    link::ipc::quiet_logs();
    let load_start = loadavg();
    let rt = setup_rt(a);
    for e in [&rt.cpu_error, &rt.mlock_error, &rt.slack_error, &rt.fifo_error].into_iter().flatten() {
        eprintln!("jitter: NOT in effect: {e}");
    }
    let policy = sim::MissPolicy { hold_misses: a.hold_misses };
    let t = Timing { policy, ..t };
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

/// `plant-sim jitter`. Exit codes: 0 success, 1 a phase failed, 2 bad option, 6 scenario rejected.
pub fn cmd(a: &JitterArgs) -> ExitCode {
    let r = match measure(a) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            if let Some(sig) = link::rt::interrupted() {
                return ExitCode::from(link::rt::signal_exit_code(sig));
            }
            return ExitCode::from(e.code());
        }
    };
    if let Err(e) = write_outputs(&r, &a.out) {
        eprintln!("error: {e}");
        return ExitCode::from(1);
    }
    if a.json {
        crate::outln!("{}", serde_json::to_string(&r.json).unwrap());
    } else {
        crate::out!("{}", table(&r));
        crate::outln!("\nwrote {0}/jitter.json, {0}/table.txt, {0}/jitter.png", a.out.display());
    }
    ExitCode::SUCCESS
}
