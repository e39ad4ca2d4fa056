//! `plant-sim hil` and `plant-sim serve`: the two-process run, its report
//! and its exit codes.
//!
//! Exit codes: 0 success, 1 other failure, 2 rejected scenario, 3 the
//! controller refused the configuration, 4 the controller died, 5 the
//! controller hung.

use crate::ipc::{self, IpcLink, LinkOptions, Mode, StartError};
use crate::log::CsvLog;
use crate::report;
use crate::scenario::Scenario;
use crate::sim::{self, CsvHooks, Hooks, LinkError, MissPolicy, NoHooks, Sample};
use serde_json::{json, Map, Value};
use shared::ipc::Wait;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Options of `hil` / `serve`.
#[derive(Clone, Debug)]
pub struct HilArgs {
    /// The scenario (already loaded and validated).
    pub scenario: Scenario,
    /// Lock-step or real-time.
    pub mode: Mode,
    /// Wake-up.
    pub wait: Wait,
    /// Real-time deadline (µs); default half the control period.
    pub deadline_us: Option<u64>,
    /// Misses the last command is held for before the failsafe.
    pub hold_misses: u32,
    /// A silent controller is declared dead/hung after this long (ms).
    pub peer_timeout_ms: u64,
    /// Spawn this controller binary (`hil`); `None` waits for one (`serve`).
    pub spawn: Option<PathBuf>,
    /// Run id (default: unique per run).
    pub run_id: Option<String>,
    /// Real-time pacing: spin the last N µs before each release.
    pub spin_us: u64,
    /// Controller precision (passed to a spawned controller).
    pub precision: String,
    /// Output directory.
    pub out: Option<PathBuf>,
    /// One JSON object on stdout.
    pub json: bool,
    /// How long to wait for the controller's acknowledgement (s).
    pub connect_timeout_s: f64,
}

/// How a two-process run ended badly.
#[derive(Debug)]
pub enum HilFailure {
    /// Bad scenario or option (exit 2).
    Rejected(String),
    /// The controller refused the configuration (exit 3).
    Refused(String),
    /// The controller died (exit 4).
    PeerDead(String),
    /// The controller hung (exit 5).
    PeerHung(String),
    /// Anything else (exit 1).
    Other(String),
    /// The plant state diverged (exit 7).
    Diverged(String),
}

impl HilFailure {
    /// The process exit code.
    pub fn code(&self) -> u8 {
        match self {
            HilFailure::Other(_) => 1,
            HilFailure::Rejected(_) => 2,
            HilFailure::Refused(_) => 3,
            HilFailure::PeerDead(_) => 4,
            HilFailure::PeerHung(_) => 5,
            HilFailure::Diverged(_) => crate::exit::DIVERGED,
        }
    }
    /// The message.
    pub fn message(&self) -> &str {
        match self {
            HilFailure::Rejected(m)
            | HilFailure::Refused(m)
            | HilFailure::PeerDead(m)
            | HilFailure::PeerHung(m)
            | HilFailure::Other(m)
            | HilFailure::Diverged(m) => m,
        }
    }
}

struct Both<'a> {
    csv: Option<&'a mut CsvHooks>,
    plot: Option<&'a mut crate::sim::Collect>,
    /// Real-time runs last as long as the scenario: report progress every this many samples.
    progress_every: u64,
    samples: u64,
    duration_s: f64,
}

impl Hooks for Both<'_> {
    fn sample(&mut self, s: &Sample) -> std::io::Result<()> {
        if self.progress_every > 0 && s.k > 0 && s.k.is_multiple_of(self.progress_every) {
            eprintln!("  … t = {:.0} s of {:.0} s ({} of {} samples)", s.t, self.duration_s, s.k, self.samples);
        }
        if let Some(p) = self.plot.as_mut() {
            p.sample(s)?;
        }
        match self.csv.as_mut() {
            Some(c) => c.sample(s),
            None => Ok(()),
        }
    }
}

fn us_stats(v: &[u64]) -> Value {
    let mut s = v.to_vec();
    s.sort_unstable();
    let f = |p: f64| ipc::percentile(&s, p).map(|x| x as f64 / 1e3);
    json!({
        "count": s.len(),
        "min": s.first().map(|x| *x as f64 / 1e3),
        "p50": f(50.0), "p99": f(99.0), "p999": f(99.9),
        "max": s.last().map(|x| *x as f64 / 1e3),
    })
}

/// Runs `hil` (spawning the controller) or `serve` (waiting for one).
pub fn run(a: HilArgs) -> Result<(), HilFailure> {
    ipc::install_signal_handlers();
    shared::ipc::quiet_logs();
    let sc = &a.scenario;
    let period_ns = (sc.control_period_s * 1e9).round() as u64;
    let deadline_ns = match a.deadline_us {
        Some(0) => return Err(HilFailure::Rejected("--deadline-us: must be > 0".into())),
        Some(us) => us * 1000,
        None => period_ns / 2,
    };
    if a.mode == Mode::Realtime && deadline_ns > period_ns {
        return Err(HilFailure::Rejected(format!("--deadline-us: must not exceed the control period ({} µs)", period_ns / 1000)));
    }
    let run_id = a.run_id.clone().unwrap_or_else(shared::ipc::new_run_id);
    let opt =
        LinkOptions { mode: a.mode, wait: a.wait, period_ns, deadline_ns, peer_timeout_ns: a.peer_timeout_ms.max(1) * 1_000_000, spin_ns: a.spin_us * 1000 };
    let n = sc.samples() as usize;
    let mut say = |m: &str| eprintln!("{m}");
    if a.spawn.is_none() {
        eprintln!("plant-sim serve: run id {run_id}; start the controller with:\n  controller run --run-id {run_id} --wait {}", a.wait.id());
    }
    let nonce = shared::rt::now_ns() ^ ((std::process::id() as u64) << 32);
    let frame = sc.controller_config().to_frame(nonce);
    let spawn = a.spawn.as_deref().map(|p| (p, a.precision.as_str()));
    let mut link = IpcLink::start(&run_id, opt, frame, spawn, Duration::from_secs_f64(a.connect_timeout_s), n, &mut say).map_err(|e| match e {
        StartError::Refused(r) => HilFailure::Refused(format!("the controller refused the configuration: {r}")),
        StartError::Other(r) => HilFailure::Other(r),
    })?;
    {
        eprintln!("hil: run {run_id}, {} {} wake-up, controller pid {}, {} ({} samples)…", a.mode.id(), a.wait.id(), link.controller_pid, sc.name, n);
    }
    let mut csv = match &a.out {
        Some(dir) => {
            std::fs::create_dir_all(dir).map_err(|e| HilFailure::Other(format!("cannot create {}: {e}", dir.display())))?;
            let p = dir.join("trajectory.csv");
            Some(CsvHooks(CsvLog::create(&p).map_err(|e| HilFailure::Other(format!("cannot create {}: {e}", p.display())))?))
        }
        None => None,
    };
    let mut plot = a.out.as_ref().map(|_| crate::sim::Collect(Vec::with_capacity(n)));
    let policy = MissPolicy { hold_misses: a.hold_misses };
    let r = {
        // Progress every 10 s of a real-time run (lock-step runs take well under a second).
        let progress_every = if a.mode == Mode::Realtime { (10.0 / sc.control_period_s).round() as u64 } else { 0 };
        let mut hooks = Both { csv: csv.as_mut(), plot: plot.as_mut(), progress_every, samples: n as u64, duration_s: sc.duration_s };
        let h: &mut dyn Hooks = if hooks.csv.is_some() || progress_every > 0 { &mut hooks } else { &mut NoHooks };
        sim::run(sc, &mut link, h, policy, &shared::rt::now_ns)
    };
    // Flush the log whatever happened.
    if let Some(c) = csv.as_mut() {
        c.0.flush().map_err(|e| HilFailure::Other(format!("cannot write trajectory.csv: {e}")))?;
    }
    let r = r.map_err(|e| HilFailure::Other(format!("cannot write trajectory.csv: {e}")))?;
    if let (Some(dir), Some(p)) = (&a.out, &plot) {
        let png = dir.join("trajectory.png");
        let title = format!("{} — {} over iceoryx2, {} {} ({} samples)", sc.name, sc.method.id(), a.mode.id(), a.wait.id(), p.0.len());
        if let Err(e) = crate::plot::trajectory_png(&png, &title, &p.0) {
            eprintln!("warning: cannot draw {}: {e}", png.display());
        }
    }
    let failed = r.aborted.is_some() || r.diverged.is_some();
    let status = link.finish(failed);
    let st = &link.stats;
    let mut obj: Map<String, Value> = report::sim_json(sc, &r);
    let mut rt = st.round_trip_ns.clone();
    rt.sort_unstable();
    let us = |p: f64| ipc::percentile(&rt, p).map(|x| x as f64 / 1e3);
    obj.insert("mode".into(), json!(a.mode.id()));
    obj.insert("wait".into(), json!(a.wait.id()));
    obj.insert("run_id".into(), json!(run_id));
    obj.insert("precision".into(), json!(a.precision));
    obj.insert("round_trip_p50_us".into(), json!(us(50.0)));
    obj.insert("round_trip_p99_us".into(), json!(us(99.0)));
    obj.insert("round_trip_p999_us".into(), json!(us(99.9)));
    obj.insert("round_trip_max_us".into(), json!(rt.last().map(|x| *x as f64 / 1e3)));
    obj.insert("deadline_misses".into(), json!(r.misses.deadline_misses));
    obj.insert("failsafe_samples".into(), json!(r.misses.failsafe_samples));
    obj.insert("late_commands".into(), json!(st.late_commands));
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
        obj.insert("deadline_us".into(), json!(deadline_ns as f64 / 1e3));
    }
    obj.insert("miss_times_s".into(), json!(r.misses.miss_times_s));
    obj.insert("failsafe_intervals_s".into(), json!(r.misses.failsafe_intervals_s));
    obj.insert("controller_exit".into(), json!(status.map(|s| s.to_string())));
    let failure = r.aborted.as_ref().map(|(k, e)| {
        let t = *k as f64 * sc.control_period_s;
        let (kind, msg) = match e {
            LinkError::PeerDead(m) => ("controller_died", m.clone()),
            LinkError::PeerHung(m) => ("controller_hung", m.clone()),
            LinkError::Other(m) => ("error", m.clone()),
        };
        (kind, *k, t, msg)
    });
    if let Some((kind, k, t, msg)) = &failure {
        obj.insert("failure".into(), json!({"kind": kind, "sample": k, "t_s": t, "message": msg, "samples_logged": r.metrics.samples}));
    }
    if let Some(dir) = &a.out {
        let p = dir.join("metrics.json");
        std::fs::write(&p, serde_json::to_string_pretty(&obj).unwrap() + "\n").map_err(|e| HilFailure::Other(format!("cannot write {}: {e}", p.display())))?;
    }
    if a.json {
        println!("{}", serde_json::to_string(&obj).unwrap());
    } else {
        print!("{}", report::sim_summary(sc, &r));
        println!("  ipc                {} {} wake-up, run {run_id}", a.mode.id(), a.wait.id());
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
            fmt_us(ipc::percentile(&c, 50.0).map(|x| x as f64 / 1e3)),
            fmt_us(ipc::percentile(&c, 99.0).map(|x| x as f64 / 1e3)),
            fmt_us(c.last().map(|x| *x as f64 / 1e3))
        );
        println!(
            "  deadlines          {} missed, {} failsafe samples, {} late commands, achieved rate {:.1} Hz",
            r.misses.deadline_misses, r.misses.failsafe_samples, st.late_commands, achieved
        );
        if a.mode == Mode::Realtime {
            let mut l: Vec<u64> = st.release_lateness_ns.iter().map(|x| (*x).max(0) as u64).collect();
            l.sort_unstable();
            println!(
                "  release lateness   p50 {} µs   p99 {} µs   max {} µs (deadline {} µs)",
                fmt_us(ipc::percentile(&l, 50.0).map(|x| x as f64 / 1e3)),
                fmt_us(ipc::percentile(&l, 99.0).map(|x| x as f64 / 1e3)),
                fmt_us(l.last().map(|x| *x as f64 / 1e3)),
                deadline_ns / 1000
            );
        }
        if let Some(dir) = &a.out {
            println!("  wrote              {}/trajectory.csv, trajectory.png, metrics.json", dir.display());
        }
    }
    if let (None, Some(d)) = (&failure, &r.diverged) {
        return Err(HilFailure::Diverged(format!("{d}; the metrics cover the {} samples before", r.metrics.samples)));
    }
    match failure {
        None => Ok(()),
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

fn fmt_us(x: Option<f64>) -> String {
    match x {
        Some(v) if v < 100.0 => format!("{v:.2}"),
        Some(v) => format!("{v:.0}"),
        None => "—".into(),
    }
}

/// Resolves the controller binary for `hil`.
pub fn controller_bin(arg: Option<&Path>) -> PathBuf {
    arg.map(|p| p.to_path_buf()).unwrap_or_else(ipc::default_controller_bin)
}
