//! `plant-sim hil` and `plant-sim serve`: the two-process run over any
//! transport of the seam, its report and its exit codes
//! ([`crate::exit`]: 0 ok, 1 failure, 3 refused / handshake mismatch,
//! 4 controller dead, 5 controller hung, 8 limits exceeded, 9 run id in use,
//! 10 output write failed, 130/143 interrupted).

use crate::exit;
use crate::link_faults::FaultyPort;
use crate::log::CsvLog;
use crate::remote::{self, Mode, Options, Remote, Spawned, StartError, Transport};
use crate::report;
use crate::scenario::Scenario;
use crate::sim::{self, CsvHooks, Hooks, LinkError, LinkState, MissPolicy, Sample};
use link::factory::{AnyPlant, DefaultListen, OpenFailure, PlantSpec};
use link::{PlantPort, Wait};
use serde_json::{json, Map, Value};
use shared::frame::precision;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Options of `hil` / `serve`.
#[derive(Clone, Debug)]
pub struct HilArgs {
    /// The scenario (already loaded and validated).
    pub scenario: Scenario,
    /// Lock-step or real-time.
    pub mode: Mode,
    /// The transport.
    pub transport: Transport,
    /// Wake-up (both processes).
    pub wait: Wait,
    /// Real-time deadline after the planned release (µs); default half the control period.
    pub deadline_us: Option<u64>,
    /// Misses the last command is held for before the failsafe.
    pub hold_misses: u32,
    /// An alive controller silent this long is hung (ms).
    pub peer_timeout_ms: u64,
    /// Spawn this controller binary (`hil`); `None` waits for one (`serve`).
    pub spawn: Option<PathBuf>,
    /// Run id (default: unique per run).
    pub run_id: Option<String>,
    /// Issue 13: the run key from this file (`--key-file`); default a fresh one per run.
    pub key_file: Option<PathBuf>,
    /// udp/uds: the address to bind (default: `127.0.0.1:0`, `@odin-ftc/<run>/plant`).
    pub bind: Option<String>,
    /// zenoh: endpoints to listen on (`tcp/ADDR:PORT`; default for `hil`: a free port on 127.0.0.1, for `serve`: `tcp/0.0.0.0:7447`).
    pub listen: Vec<String>,
    /// zenoh: endpoints to connect to (the controller's `--listen`, or a router).
    pub connect: Vec<String>,
    /// Real-time pacing: spin the last N µs before each release.
    pub spin_us: u64,
    /// Controller precision (`f64` | `f32`), carried in the configuration.
    pub precision: String,
    /// Output directory.
    pub out: Option<PathBuf>,
    /// One JSON object on stdout.
    pub json: bool,
    /// How long to wait for the controller's acknowledgement (s).
    pub connect_timeout_s: f64,
    /// Exit 8 if the run has more deadline misses than this.
    pub max_misses: Option<u64>,
    /// Exit 8 if the run spends longer than this under the failsafe (s).
    pub max_failsafe_s: Option<f64>,
    /// Pin the plant to this CPU; the controller it starts inherits it unless `peer_cpu` says otherwise.
    pub cpu: Option<usize>,
    /// Pin the controller process it starts (or QEMU) to this CPU.
    pub peer_cpu: Option<usize>,
}

/// `--cpu`: pins the plant (this thread, and so every thread and process it
/// starts after) before anything of the run exists. A CPU this machine
/// cannot run on is a usage error naming the online CPUs.
pub fn place_plant(a: &HilArgs) -> Result<(), HilFailure> {
    match a.cpu {
        Some(c) => pin("--cpu", 0, c),
        None => Ok(()),
    }
}

/// Pins process `pid` (0: this one) to CPU `c` for option `flag`; a refusal is a usage error naming the online CPUs.
fn pin(flag: &str, pid: u32, c: usize) -> Result<(), HilFailure> {
    crate::cpu::set_affinity(pid as i32, &[c])
        .map_err(|e| HilFailure::Usage(format!("{flag} {c}: sched_setaffinity: {e} (online CPUs: {})", crate::cpu::list(&crate::cpu::online_cpus()))))
}

/// How a two-process run ended badly.
#[derive(Debug)]
#[non_exhaustive]
pub enum HilFailure {
    /// A command-line option that does not apply or is malformed (exit 2).
    Usage(String),
    /// Bad scenario or option (exit 6).
    Rejected(String),
    /// The controller refused the configuration or the handshake disagreed (exit 3).
    Refused(String),
    /// The controller died (exit 4).
    PeerDead(String),
    /// The controller hung (exit 5).
    PeerHung(String),
    /// The run exceeded `--max-misses` / `--max-failsafe-s` (exit 8).
    LimitsExceeded(String),
    /// The run id is in use (exit 9).
    RunIdInUse(String),
    /// An output file could not be written (exit 10).
    Output(String),
    /// SIGINT / SIGTERM (exit 130 / 143).
    Interrupted(i32, String),
    /// Anything else (exit 1).
    Other(String),
    /// The plant state diverged (exit 7).
    Diverged(String),
}

impl HilFailure {
    /// The process exit code.
    pub fn code(&self) -> u8 {
        match self {
            HilFailure::Other(_) => exit::FAILURE,
            HilFailure::Usage(_) => exit::USAGE,
            HilFailure::Rejected(_) => exit::SCENARIO_REJECTED,
            HilFailure::Refused(_) => exit::REFUSED,
            HilFailure::PeerDead(_) => exit::PEER_DEAD,
            HilFailure::PeerHung(_) => exit::PEER_HUNG,
            HilFailure::LimitsExceeded(_) => exit::LIMITS_EXCEEDED,
            HilFailure::RunIdInUse(_) => exit::RUN_ID_IN_USE,
            HilFailure::Output(_) => exit::OUTPUT_FAILED,
            HilFailure::Interrupted(s, _) => link::rt::signal_exit_code(*s),
            HilFailure::Diverged(_) => exit::DIVERGED,
        }
    }
    /// The message.
    pub fn message(&self) -> &str {
        match self {
            HilFailure::Usage(m)
            | HilFailure::Rejected(m)
            | HilFailure::Refused(m)
            | HilFailure::PeerDead(m)
            | HilFailure::PeerHung(m)
            | HilFailure::LimitsExceeded(m)
            | HilFailure::RunIdInUse(m)
            | HilFailure::Output(m)
            | HilFailure::Interrupted(_, m)
            | HilFailure::Other(m)
            | HilFailure::Diverged(m) => m,
        }
    }
}

struct Both<'a> {
    csv: Option<&'a mut CsvHooks>,
    /// Real-time runs last as long as the scenario: report progress every this many samples.
    progress_every: u64,
    samples: u64,
    duration_s: f64,
    counts: [u64; 4],
}

impl Hooks for Both<'_> {
    fn sample(&mut self, s: &Sample) -> std::io::Result<()> {
        self.counts[s.link as usize] += 1;
        if self.progress_every > 0 && s.k > 0 && s.k.is_multiple_of(self.progress_every) {
            eprintln!("  … t = {:.0} s of {:.0} s ({} of {} samples)", s.t, self.duration_s, s.k, self.samples);
        }
        match self.csv.as_mut() {
            Some(c) => c.sample(s),
            None => Ok(()),
        }
    }
}

/// Percentile (nearest rank) of a sorted slice.
pub fn percentile(sorted: &[u64], p: f64) -> Option<u64> {
    if sorted.is_empty() {
        return None;
    }
    let r = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    Some(sorted[r.clamp(1, sorted.len()) - 1])
}

fn us_stats(v: &[u64]) -> Value {
    let mut s = v.to_vec();
    s.sort_unstable();
    let f = |p: f64| percentile(&s, p).map(|x| x as f64 / 1e3);
    json!({
        "count": s.len(),
        "min": s.first().map(|x| *x as f64 / 1e3),
        "p50": f(50.0), "p99": f(99.0), "p999": f(99.9),
        "max": s.last().map(|x| *x as f64 / 1e3),
    })
}

/// The arguments of `controller run` that reach `port`.
pub fn controller_args<P: PlantPort>(port: &P, precision: &str) -> Vec<String> {
    let mut v = vec!["run".to_string(), "--transport".into(), port.transport().into()];
    v.extend(port.connect_args());
    v.extend(["--wait".into(), port.wait().id().into(), "--precision".into(), precision.into()]);
    v
}

fn shell_quote(s: &str) -> String {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "-_./@:=+,".contains(c)) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// What a transport adds to a run: a word on the start line, a step before
/// the controller is stopped, its own JSON keys and summary lines. Every
/// port goes through the same [`run_over`]; this is all that differs.
pub trait PortReport: PlantPort {
    /// Said on the start line (e.g. the board and its step clock).
    fn describe(&self) -> String {
        String::new()
    }
    /// Called before the controller is stopped, after a run that did not fail
    /// (a board is asked for its receive counters).
    fn before_finish(&mut self) {}
    /// How long a controller that answered the last state may take to exit
    /// before it is stopped (a firmware under QEMU never exits by itself).
    fn exit_grace(&self) -> Duration {
        Duration::from_secs(2)
    }
    /// The transport's own keys of the run's JSON.
    fn report(&self, _obj: &mut Map<String, Value>) {}
    /// The transport's own lines of the printed summary.
    fn summary(&self) -> Vec<String> {
        Vec::new()
    }
}

impl PortReport for AnyPlant {}

/// A controller the caller started (QEMU) or that runs elsewhere (a board):
/// `run_over` neither spawns nor prints a hint for it.
pub struct Given {
    /// The process, if it is one of ours (always stopped and reaped at the end).
    pub child: Option<Spawned>,
    /// What it is, for the start line.
    pub what: String,
}

/// The plant side's timing options from the command line, checked.
pub fn options(a: &HilArgs) -> Result<Options, HilFailure> {
    let period_ns = (a.scenario.control_period_s * 1e9).round() as u64;
    let deadline_ns = match a.deadline_us {
        Some(us) => us.saturating_mul(1000),
        None => period_ns / 2,
    };
    if a.mode == Mode::Realtime && deadline_ns > period_ns {
        return Err(HilFailure::Rejected(format!("--deadline-us: must not exceed the control period ({} µs)", period_ns / 1000)));
    }
    Ok(Options { mode: a.mode, period_ns, deadline_ns, peer_timeout_ns: a.peer_timeout_ms.saturating_mul(1_000_000), spin_ns: a.spin_us * 1000 })
}

/// Runs `hil` (spawning the controller) or `serve` (waiting for one).
pub fn run(a: HilArgs) -> Result<(), HilFailure> {
    link::rt::install_interrupt_flag();
    link::ipc::quiet_logs();
    let opt = options(&a)?;
    place_plant(&a)?;
    let run_id = a.run_id.clone().unwrap_or_else(link::ipc::new_run_id);
    // Issue 13: the run id is claimed in the private root for the whole run;
    // a second run with it is refused here and touches nothing of the first.
    let root = link::root::Root::open_default().map_err(|e| HilFailure::Other(format!("private root: {e}")))?;
    let _claim = link::runid::RunLock::acquire(&root, &run_id).map_err(|e| match e {
        link::runid::LockError::InUse { .. } => HilFailure::RunIdInUse(e.to_string()),
        e => HilFailure::Other(e.to_string()),
    })?;
    if a.transport == Transport::Serial {
        // `hil --transport serial` is dispatched to `plant_sim::serial` by main; `serve` has no serial side.
        return Err(HilFailure::Other("--transport serial: use `plant-sim hil --transport serial --controller qemu` or `--serial DEVICE`".into()));
    }
    let spec = PlantSpec {
        key: run_key(&a)?,
        bind: a.bind.clone(),
        listen: a.listen.clone(),
        connect: a.connect.clone(),
        default_listen: if a.spawn.is_some() { DefaultListen::LoopbackFreePort } else { DefaultListen::AnyInterface },
        ..PlantSpec::new(a.transport, run_id.as_str(), a.wait)
    };
    let port = link::factory::open_plant(spec)?;
    run_over(&a, port, opt, &run_id, None)
}

impl From<OpenFailure> for HilFailure {
    fn from(e: OpenFailure) -> Self {
        match e {
            OpenFailure::Usage(m) => HilFailure::Usage(m),
            OpenFailure::InUse(m) => HilFailure::RunIdInUse(m),
            e => HilFailure::Other(e.to_string()),
        }
    }
}

/// Issue 13: the key of `--key-file`, if given (refused, exit 3, naming the file and the reason, when not a 0600 key file of this user).
fn run_key(a: &HilArgs) -> Result<Option<link::root::key::RunKey>, HilFailure> {
    match &a.key_file {
        Some(p) => link::root::key::RunKey::from_file(p).map(Some).map_err(|e| HilFailure::Refused(format!("--key-file: {e}"))),
        None => Ok(None),
    }
}

fn start_failure(e: StartError) -> HilFailure {
    match e {
        StartError::Refused(r) => HilFailure::Refused(format!("the controller refused the configuration: {r}")),
        StartError::PeerDead(r) => HilFailure::PeerDead(format!("controller died: {r}")),
        StartError::Interrupted(s) => HilFailure::Interrupted(s, format!("interrupted by {} while waiting for the controller", link::rt::signal_name(s))),
        e => HilFailure::Other(e.to_string()),
    }
}

/// The run over `port`: spawn the controller (`a.spawn`), print the hint
/// (`serve`) or take the one `given`; handshake, closed loop, outputs, report.
pub fn run_over<P: PortReport>(a: &HilArgs, port: P, opt: Options, run_id: &str, given: Option<Given>) -> Result<(), HilFailure> {
    let sc = &a.scenario;
    // Every port goes through the link fault injector (a pass-through without a `[link]` table).
    let port = FaultyPort::new(port, sc.link.clone());
    let n = sc.samples() as usize;
    let args = controller_args(&port, &a.precision);
    let transport = port.transport();
    let what = given.as_ref().map(|g| format!(" ({})", g.what)).unwrap_or_default();
    let starts_one = match &given {
        Some(g) => g.child.is_some(),
        None => a.spawn.is_some(),
    };
    if let (Some(c), false) = (a.peer_cpu, starts_one) {
        return Err(HilFailure::Usage(format!(
            "--peer-cpu {c}: this run starts no controller process to place (`serve` waits for one, a board on a serial line is none); pin it where it runs (`taskset -c {c} controller run …`)"
        )));
    }
    let child = match (given, &a.spawn) {
        (Some(g), _) => g.child,
        (None, Some(bin)) => Some(Spawned::start(bin, &args).map_err(HilFailure::Other)?),
        (None, None) => {
            let bin = default_controller_bin();
            let cmd: Vec<String> = std::iter::once(bin.display().to_string()).chain(args.iter().cloned()).map(|s| shell_quote(&s)).collect();
            eprintln!("plant-sim serve: run id {run_id} over {transport}; start the controller with:\n  {}", cmd.join(" "));
            if transport == "zenoh" {
                eprintln!("  (from another host: give --connect this host's address, tcp/HOST:PORT)");
            }
            None
        }
    };
    // `--peer-cpu`: the controller (or QEMU) moves before the handshake.
    if let (Some(c), Some(pid)) = (a.peer_cpu, child.as_ref().map(Spawned::pid).filter(|&p| p != 0)) {
        pin("--peer-cpu", pid, c)?;
    }
    let nonce = link::rt::now_ns() ^ ((std::process::id() as u64) << 32);
    let mut frame = sc.controller_config().to_frame(nonce);
    frame.wait = a.wait.code();
    frame.precision = precision::from_id(&a.precision).ok_or_else(|| HilFailure::Rejected(format!("--precision: unknown `{}`", a.precision)))?;
    let frame = frame.seal();
    let mut link = Remote::start(port, opt, frame, child, Duration::from_secs_f64(a.connect_timeout_s), n).map_err(start_failure)?;
    {
        let pid = match link.controller_pid() {
            0 => "no pid".to_string(),
            p => format!("pid {p}"),
        };
        let build = match link.ack.build_str() {
            "" => String::new(),
            b => format!(", {b}"),
        };
        let extra = link.port().inner().describe();
        eprintln!(
            "hil: run {run_id} over {transport}{what}, {} {} wake-up, controller {pid}{build}{}{extra}, {} ({} samples)…",
            a.mode.id(),
            a.wait.id(),
            if extra.is_empty() { "" } else { "; " },
            sc.name,
            n
        );
    }
    let mut csv = match &a.out {
        Some(dir) => {
            std::fs::create_dir_all(dir).map_err(|e| HilFailure::Output(format!("cannot create {}: {e}", dir.display())))?;
            let p = dir.join("trajectory.csv");
            Some(CsvHooks(CsvLog::create(&p).map_err(|e| HilFailure::Output(format!("cannot create {}: {e}", p.display())))?))
        }
        None => None,
    };
    let policy = MissPolicy { hold_misses: a.hold_misses };
    let (r, counts) = {
        // Progress every 10 s of a real-time run (lock-step runs take well under a second).
        let progress_every = if a.mode == Mode::Realtime && !a.json { (10.0 / sc.control_period_s).round() as u64 } else { 0 };
        let mut hooks = Both { csv: csv.as_mut(), progress_every, samples: n as u64, duration_s: sc.duration_s, counts: [0; 4] };
        let r = sim::run(sc, &mut link, &mut hooks, policy, &link::rt::now_ns);
        (r, hooks.counts)
    };
    let failed = r.as_ref().map(|r| r.aborted.is_some() || r.diverged.is_some()).unwrap_or(true);
    // Stop the controller first (it must never outlive the run), then write outputs.
    if !failed {
        link.port_mut().inner_mut().before_finish();
    }
    let grace = if failed { Duration::ZERO } else { link.port().inner().exit_grace() };
    // Only a process this plant started is on this machine for sure (a
    // controller that connected may be on another host, its pid not ours).
    let controller_cpus = link.child.as_ref().map(Spawned::pid).filter(|&p| p != 0).and_then(|p| crate::cpu::affinity_of(p as i32));
    let status = link.finish(grace);
    if let Some(c) = csv.as_mut() {
        c.0.flush().map_err(|e| HilFailure::Output(format!("cannot write trajectory.csv: {e}")))?;
    }
    let r = r.map_err(|e| HilFailure::Output(format!("cannot write trajectory.csv: {e}")))?;
    let st = &link.stats;
    let mut obj: Map<String, Value> = report::sim_json(sc, &r);
    let mut rt = st.round_trip_ns.clone();
    rt.sort_unstable();
    let us = |p: f64| percentile(&rt, p).map(|x| x as f64 / 1e3);
    let interrupted = match &r.aborted {
        Some((_, LinkError::Interrupted(s))) => Some(*s),
        _ => None,
    };
    let failsafe_s = r.misses.failsafe_samples as f64 * sc.control_period_s;
    let mut limit_msgs = Vec::new();
    if let Some(m) = a.max_misses {
        if r.misses.deadline_misses > m {
            limit_msgs.push(format!("{} deadline misses > --max-misses {m}", r.misses.deadline_misses));
        }
    }
    if let Some(m) = a.max_failsafe_s {
        if failsafe_s > m {
            limit_msgs.push(format!("{failsafe_s:.3} s under the failsafe > --max-failsafe-s {m}"));
        }
    }
    obj.insert("interrupted".into(), json!(interrupted.is_some()));
    obj.insert("within_limits".into(), json!(limit_msgs.is_empty()));
    obj.insert("mode".into(), json!(a.mode.id()));
    obj.insert("transport".into(), json!(transport));
    obj.insert("wait".into(), json!(a.wait.id()));
    obj.insert("run_id".into(), json!(run_id));
    obj.insert("precision".into(), json!(precision::id(link.ack.precision).unwrap_or("?")));
    obj.insert("controller_pid".into(), json!(link.controller_pid()));
    // Where the two processes ran, as the kernel reports it at the end of the run.
    obj.insert("plant_cpus".into(), json!(crate::cpu::affinity()));
    obj.insert("controller_cpus".into(), json!(controller_cpus));
    obj.insert("controller_build".into(), json!(link.ack.build_str()));
    obj.insert("round_trip_p50_us".into(), json!(us(50.0)));
    obj.insert("round_trip_p99_us".into(), json!(us(99.0)));
    obj.insert("round_trip_p999_us".into(), json!(us(99.9)));
    obj.insert("round_trip_max_us".into(), json!(rt.last().map(|x| *x as f64 / 1e3)));
    obj.insert("deadline_misses".into(), json!(r.misses.deadline_misses));
    obj.insert("failsafe_samples".into(), json!(r.misses.failsafe_samples));
    obj.insert("failsafe_s".into(), json!(failsafe_s));
    obj.insert("late_commands".into(), json!(st.late_commands));
    let names = [LinkState::Fresh, LinkState::Late, LinkState::Held, LinkState::Failsafe];
    obj.insert("link_samples".into(), Value::Object(names.iter().map(|s| (s.id().to_string(), json!(counts[*s as usize]))).collect()));
    // Issue 13: everything dropped — by the port (not a frame of the run, or
    // its seal did not open) or by the plant's checks on the command.
    let ps = link.port().stats();
    let mut rejected = ps.rejected;
    rejected.merge(&link.rejected);
    obj.insert("foreign_frames".into(), json!(ps.foreign + rejected.total()));
    let mut by_kind = serde_json::Map::new();
    by_kind.insert("transport".into(), json!(ps.foreign));
    for (k, n) in rejected.by_kind() {
        by_kind.insert(k.into(), json!(n));
    }
    obj.insert("foreign_by_kind".into(), Value::Object(by_kind));
    obj.insert("link_faults".into(), serde_json::to_value(link.port().counts()).expect("plain counts"));
    obj.insert("max_misses".into(), json!(a.max_misses));
    obj.insert("max_failsafe_s".into(), json!(a.max_failsafe_s));
    let achieved = match a.mode {
        Mode::Realtime if st.last_release_ns > st.first_release_ns && st.exchanges > 1 => {
            (st.exchanges - 1) as f64 * 1e9 / (st.last_release_ns - st.first_release_ns) as f64
        }
        _ if r.wall_time_s > 0.0 => r.metrics.samples as f64 / r.wall_time_s,
        _ => 0.0,
    };
    obj.insert("achieved_rate_hz".into(), json!(achieved));
    obj.insert("compute_us".into(), us_stats(&st.compute_ns));
    if a.mode == Mode::Realtime {
        let late: Vec<u64> = st.release_lateness_ns.iter().map(|x| (*x).max(0) as u64).collect();
        obj.insert("release_lateness_us".into(), us_stats(&late));
        obj.insert("deadline_us".into(), json!(opt_deadline_us(a, sc)));
    }
    obj.insert("miss_times_s".into(), json!(r.misses.miss_times_s));
    obj.insert("failsafe_intervals_s".into(), json!(r.misses.failsafe_intervals_s));
    obj.insert("controller_exit".into(), json!(status.map(|s| s.to_string())));
    link.port().inner().report(&mut obj);
    let failure = r.aborted.as_ref().map(|(k, e)| {
        let t = *k as f64 * sc.control_period_s;
        let (kind, msg) = match e {
            LinkError::PeerDead(m) => ("controller_died", m.clone()),
            LinkError::PeerHung(m) => ("controller_hung", m.clone()),
            LinkError::Interrupted(s) => ("interrupted", format!("interrupted by {}", link::rt::signal_name(*s))),
            LinkError::Other(m) => ("error", m.clone()),
        };
        (kind, *k, t, msg)
    });
    if let Some((kind, k, t, msg)) = &failure {
        obj.insert("failure".into(), json!({"kind": kind, "sample": k, "t_s": t, "message": msg, "samples_logged": r.metrics.samples}));
    }
    if let Some(dir) = &a.out {
        let p = dir.join("metrics.json");
        crate::out::write_atomic(&p, (serde_json::to_string_pretty(&obj).unwrap() + "\n").as_bytes())
            .map_err(|e| HilFailure::Output(format!("cannot write {}: {e}", p.display())))?;
    }
    // Every figure `sim --out` draws, from the CSV just written, and for a
    // real-time run the timing figure (lateness, round trip, failsafe
    // intervals shaded). A figure that fails loses nothing; an interrupted
    // run gets none.
    if let (Some(dir), None) = (&a.out, interrupted) {
        let title = format!("{} — {} over {transport}, {} {} ({} samples)", sc.name, sc.method.id(), a.mode.id(), a.wait.id(), r.metrics.samples);
        if r.metrics.samples == 0 {
            eprintln!("warning: no samples: no figures drawn in {}", dir.display());
        } else if let Err(e) = crate::plot::figures_for_dir(dir, &title) {
            eprintln!("warning: figures not drawn: {e}");
        }
    }
    if a.json {
        println!("{}", serde_json::to_string(&obj).unwrap());
    } else {
        print_summary(a, sc, &r, &link.stats, &rt, transport, run_id, counts, controller_cpus.as_deref());
        for l in link.port().inner().summary() {
            println!("  {l}");
        }
        if link.port().faults().any() {
            let c = serde_json::to_value(link.port().counts()).expect("plain counts");
            let nz: Vec<String> = c.as_object().into_iter().flatten().filter(|(_, v)| v.as_u64() != Some(0)).map(|(k, v)| format!("{k} {v}")).collect();
            println!("  link faults        {} (seed {})", if nz.is_empty() { "none hit".into() } else { nz.join(", ") }, link.port().faults().seed);
        }
    }
    if let Some(s) = interrupted {
        return Err(HilFailure::Interrupted(s, format!("interrupted by {} — {} samples logged, outputs whole", link::rt::signal_name(s), r.metrics.samples)));
    }
    if let (None, Some(d)) = (&failure, &r.diverged) {
        return Err(HilFailure::Diverged(format!("{d}; the metrics cover the {} samples before", r.metrics.samples)));
    }
    match failure {
        None if limit_msgs.is_empty() => Ok(()),
        None => Err(HilFailure::LimitsExceeded(format!("limits exceeded: {}", limit_msgs.join("; ")))),
        Some((kind, k, t, msg)) => {
            let m = format!("{msg} — at sample {k} (t = {t:.2} s); {} samples logged and flushed", r.metrics.samples);
            Err(match kind {
                "controller_died" => HilFailure::PeerDead(format!("controller died: {m}")),
                "controller_hung" => HilFailure::PeerHung(format!("controller hung: {m}")),
                _ => HilFailure::Other(m),
            })
        }
    }
}

fn opt_deadline_us(a: &HilArgs, sc: &Scenario) -> f64 {
    match a.deadline_us {
        Some(us) => us as f64,
        None => (sc.control_period_s * 1e9).round() / 2.0 / 1e3,
    }
}

#[allow(clippy::too_many_arguments)]
fn print_summary(
    a: &HilArgs,
    sc: &Scenario,
    r: &sim::RunResult,
    st: &remote::Stats,
    rt: &[u64],
    transport: &str,
    run_id: &str,
    counts: [u64; 4],
    controller_cpus: Option<&[usize]>,
) {
    let us = |p: f64| percentile(rt, p).map(|x| x as f64 / 1e3);
    print!("{}", report::sim_summary(sc, r));
    println!("  link               {transport}, {} {} wake-up, run {run_id}", a.mode.id(), a.wait.id());
    if a.cpu.is_some() || a.peer_cpu.is_some() {
        let c = controller_cpus.map(crate::cpu::list).unwrap_or_else(|| "not known".into());
        println!("  cpus               plant {}, controller {c}", crate::cpu::list(&crate::cpu::affinity()));
    }
    println!(
        "  round trip         p50 {} µs   p99 {} µs   p99.9 {} µs   max {} µs  ({} samples)",
        fmt_us(us(50.0)),
        fmt_us(us(99.0)),
        fmt_us(us(99.9)),
        fmt_us(rt.last().map(|x| *x as f64 / 1e3)),
        rt.len()
    );
    let mut c = st.compute_ns.clone();
    c.sort_unstable();
    println!(
        "  controller step    p50 {} µs   p99 {} µs   max {} µs (inside the controller process)",
        fmt_us(percentile(&c, 50.0).map(|x| x as f64 / 1e3)),
        fmt_us(percentile(&c, 99.0).map(|x| x as f64 / 1e3)),
        fmt_us(c.last().map(|x| *x as f64 / 1e3))
    );
    println!(
        "  deadlines          {} missed ({} late, {} held, {} failsafe samples), achieved rate {:.1} Hz",
        r.misses.deadline_misses,
        counts[1],
        counts[2],
        counts[3],
        achieved_rate(a, r, st)
    );
    if a.mode == Mode::Realtime {
        let mut l: Vec<u64> = st.release_lateness_ns.iter().map(|x| (*x).max(0) as u64).collect();
        l.sort_unstable();
        println!(
            "  release lateness   p50 {} µs   p99 {} µs   max {} µs (deadline {} µs after the planned release)",
            fmt_us(percentile(&l, 50.0).map(|x| x as f64 / 1e3)),
            fmt_us(percentile(&l, 99.0).map(|x| x as f64 / 1e3)),
            fmt_us(l.last().map(|x| *x as f64 / 1e3)),
            opt_deadline_us(a, sc)
        );
    }
    if let Some(dir) = &a.out {
        println!("  wrote              {}/trajectory.csv, metrics.json, figures (PNG + SVG)", dir.display());
    }
}

fn achieved_rate(a: &HilArgs, r: &sim::RunResult, st: &remote::Stats) -> f64 {
    match a.mode {
        Mode::Realtime if st.last_release_ns > st.first_release_ns && st.exchanges > 1 => {
            (st.exchanges - 1) as f64 * 1e9 / (st.last_release_ns - st.first_release_ns) as f64
        }
        _ if r.wall_time_s > 0.0 => r.metrics.samples as f64 / r.wall_time_s,
        _ => 0.0,
    }
}

fn fmt_us(x: Option<f64>) -> String {
    match x {
        Some(v) if v < 100.0 => format!("{v:.2}"),
        Some(v) => format!("{v:.0}"),
        None => "—".into(),
    }
}

/// Where the `controller` binary is by default: next to this executable
/// (absolute, so the hint `serve` prints works from any directory).
pub fn default_controller_bin() -> PathBuf {
    let exe = std::env::current_exe().unwrap_or_default();
    let dir = exe.parent().map(|p| p.to_path_buf()).unwrap_or_default();
    // Test binaries live in target/<profile>/deps; the binaries one level up.
    let cand = dir.join("controller");
    if cand.exists() {
        return cand;
    }
    dir.parent().map(|p| p.join("controller")).unwrap_or(cand)
}

/// Resolves the controller binary for `hil`.
pub fn controller_bin(arg: Option<&Path>) -> PathBuf {
    arg.map(|p| p.to_path_buf()).unwrap_or_else(default_controller_bin)
}
