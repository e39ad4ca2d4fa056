//! `plant-sim`: run scenarios, reproduce Table 1, run the plant against a
//! controller process.
//!
//! Exit codes: the one table in [`plant_sim::exit`] (0 success, 1 failure,
//! 2 usage, 3 refused, 4 controller dead, 5 hung, 6 scenario rejected,
//! 8 limits exceeded, 9 run id in use, 10 output failed, 130/143 signals).

use clap::{Parser, Subcommand, ValueEnum};
use controller::Method;
use plant_sim::exit;
use plant_sim::link::{Mode, Transport};
use plant_sim::log::CsvLog;
use plant_sim::report;
use plant_sim::scenario::{Scenario, ScenarioError};
use plant_sim::sim::{self, CsvHooks, InProcess, Link, MissPolicy, NoHooks};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "plant-sim", version, about = "ODIN-class AUV plant simulator for the FTESO-FTC-PAM controller")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run one scenario in-process.
    Sim {
        /// case1 | case2 | case3 | PATH to a scenario TOML.
        #[arg(long)]
        scenario: String,
        /// Override the scenario's method.
        #[arg(long, value_parser = parse_method)]
        method: Option<Method>,
        /// Write DIR/trajectory.csv and DIR/metrics.json.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print exactly one JSON object on stdout.
        #[arg(long)]
        json: bool,
        /// Controller scalar precision.
        #[arg(long, value_enum, default_value = "f64")]
        precision: PrecisionArg,
    },
    /// Two processes (iceoryx2, UDP or Unix socket): spawn the controller and run a scenario against it.
    Hil {
        #[command(flatten)]
        run: RunArgs,
        /// The controller binary (default: `controller` next to this executable).
        #[arg(long)]
        controller_bin: Option<PathBuf>,
        /// How long to wait for the controller to acknowledge its configuration (s, 0 < S ≤ 86400).
        #[arg(long, default_value_t = 10.0, value_parser = parse_timeout_s)]
        connect_timeout_s: f64,
    },
    /// The plant side alone: prints the `controller run …` command to start in another terminal, and waits for it.
    Serve {
        #[command(flatten)]
        run: RunArgs,
        /// How long to wait for a controller to connect (s, 0 < S ≤ 86400).
        #[arg(long, default_value_t = 120.0, value_parser = parse_timeout_s)]
        connect_timeout_s: f64,
    },
    /// Run the 3 cases × 3 methods and print Table 1 beside the paper's.
    Table1 {
        /// Write DIR/table1.md and DIR/table1.json.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Parallel runs (default: number of CPUs).
        #[arg(long)]
        jobs: Option<usize>,
    },
    /// Build the Cortex-M firmware, replay Case 1 on it under QEMU, compare with the host, print cost per step; fails on a budget violation.
    Mcu {
        /// Print exactly one JSON object on stdout (a key per method).
        #[arg(long)]
        json: bool,
        /// Control samples of Case 1 replayed per method.
        #[arg(long, default_value_t = plant_sim::mcu::DEFAULT_STEPS)]
        steps: usize,
    },
    /// Wake-up lateness, IPC round trip (iceoryx2 busy/event, UDP and Unix-socket baselines) and controller compute time, as histograms.
    Jitter(plant_sim::jitter::JitterArgs),
}

/// Options shared by `hil` and `serve`.
#[derive(clap::Args)]
struct RunArgs {
    /// case1 | case2 | case3 | PATH to a scenario TOML.
    #[arg(long)]
    scenario: String,
    /// Override the scenario's method.
    #[arg(long, value_parser = parse_method)]
    method: Option<Method>,
    /// lockstep (exact, as fast as possible) | realtime (paced on the control period).
    #[arg(long, value_enum, default_value = "lockstep")]
    mode: Mode,
    /// The link to the controller.
    #[arg(long, value_enum, default_value = "iceoryx2")]
    transport: Transport,
    /// Wake-up of both processes: event (notification / ppoll) | busy (spin).
    #[arg(long, value_enum, default_value = "event")]
    wait: WaitArg,
    /// Real-time: a command must arrive within this time after its state's planned release (µs, 1 ≤ N ≤ 10 000 000; default half the period).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    deadline_us: Option<u64>,
    /// Real-time: hold the last command for this many consecutive misses, then zero thrust.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(0..=1_000_000))]
    hold_misses: u32,
    /// A controller alive but silent this long is reported hung (ms, 1 ≤ N ≤ 3 600 000); a dead one is reported at once.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..=3_600_000))]
    peer_timeout_ms: u64,
    /// Real-time pacing: sleep to the release time minus this, then spin (µs, ≤ 1 000 000; 0 = pure clock_nanosleep).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u64).range(0..=1_000_000))]
    spin_us: u64,
    /// Run id (iceoryx2 service names, the default Unix socket name; default: unique per run).
    #[arg(long, value_parser = parse_run_id)]
    run_id: Option<String>,
    /// udp/uds: the address the plant binds (default 127.0.0.1:0, resp. @odin-ftc/RUN/plant).
    #[arg(long)]
    bind: Option<String>,
    /// Controller precision (both sides must agree; carried in the configuration).
    #[arg(long, value_enum, default_value = "f64")]
    precision: PrecisionArg,
    /// Exit 8 if the run has more deadline misses than this.
    #[arg(long)]
    max_misses: Option<u64>,
    /// Exit 8 if the run spends longer than this under the zero-thrust failsafe (s, ≥ 0).
    #[arg(long, value_parser = parse_nonneg_s)]
    max_failsafe_s: Option<f64>,
    /// Write DIR/trajectory.csv and DIR/metrics.json.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print exactly one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum WaitArg {
    Event,
    Busy,
}

impl WaitArg {
    fn wait(self) -> shared::link::Wait {
        match self {
            WaitArg::Event => shared::link::Wait::Event,
            WaitArg::Busy => shared::link::Wait::Busy,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum PrecisionArg {
    F64,
    F32,
}

impl PrecisionArg {
    fn id(self) -> &'static str {
        match self {
            PrecisionArg::F64 => "f64",
            PrecisionArg::F32 => "f32",
        }
    }
}

fn parse_method(s: &str) -> Result<Method, String> {
    Method::from_id(s).ok_or_else(|| format!("unknown method `{s}` (expected one of: {})", Method::ALL.map(|m| m.id()).join(", ")))
}

fn parse_finite(s: &str) -> Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|_| format!("`{s}` is not a number"))?;
    if !v.is_finite() {
        return Err(format!("`{s}` is not a finite number"));
    }
    Ok(v)
}

fn parse_timeout_s(s: &str) -> Result<f64, String> {
    let v = parse_finite(s)?;
    if !(v > 0.0 && v <= 86_400.0) {
        return Err(format!("{v} is out of range (0 < S ≤ 86400)"));
    }
    Ok(v)
}

fn parse_nonneg_s(s: &str) -> Result<f64, String> {
    let v = parse_finite(s)?;
    if !(0.0..=1e9).contains(&v) {
        return Err(format!("{v} is out of range (0 ≤ S ≤ 1e9)"));
    }
    Ok(v)
}

fn parse_run_id(s: &str) -> Result<String, String> {
    // Issue 13: one definition of a well-formed run id (shared::runid).
    shared::runid::validate(s).map(|()| s.to_string()).map_err(|e| format!("{s:?}: {e}"))
}

enum Failure {
    Rejected(String),
    Interrupted(i32, String),
    Output(String),
    Other(String),
}

impl From<ScenarioError> for Failure {
    fn from(e: ScenarioError) -> Self {
        Failure::Rejected(e.to_string())
    }
}

fn load(scenario: &str, method: Option<Method>) -> Result<Scenario, Failure> {
    let sc = Scenario::load(scenario)?;
    Ok(match method {
        None => sc,
        Some(m) => sc.with_method(m),
    })
}

fn io<'a>(what: &str, p: &'a Path) -> impl Fn(std::io::Error) -> Failure + 'a {
    let what = what.to_string();
    move |e| Failure::Output(format!("{what} {}: {e}", p.display()))
}

fn run_sim(sc: &Scenario, precision: &str, out: Option<&Path>) -> Result<sim::RunResult, Failure> {
    run_sim_collect(sc, precision, out).map(|(r, _)| r)
}

fn run_sim_collect(sc: &Scenario, precision: &str, out: Option<&Path>) -> Result<(sim::RunResult, Vec<sim::Sample>), Failure> {
    let mut link: Box<dyn Link> = match precision {
        "f32" => Box::new(InProcess::<f32>::new(sc).map_err(|e| Failure::Rejected(e.to_string()))?),
        _ => Box::new(InProcess::<f64>::new(sc).map_err(|e| Failure::Rejected(e.to_string()))?),
    };
    let r = match out {
        Some(dir) => {
            std::fs::create_dir_all(dir).map_err(io("cannot create", dir))?;
            let p = dir.join("trajectory.csv");
            let mut csv = CsvHooks(CsvLog::create(&p).map_err(io("cannot create", &p))?);
            let mut plot = sim::Collect::default();
            let r = sim::run(sc, link.as_mut(), &mut sim::Tee(&mut csv, &mut plot), MissPolicy::default(), &sim::no_clock).map_err(io("cannot write", &p))?;
            csv.0.flush().map_err(io("cannot write", &p))?;
            (r, plot.0)
        }
        None => (sim::run(sc, link.as_mut(), &mut NoHooks, MissPolicy::default(), &sim::no_clock).map_err(|e| Failure::Other(e.to_string()))?, Vec::new()),
    };
    Ok(r)
}

fn cmd_sim(scenario: &str, method: Option<Method>, out: Option<&Path>, json: bool, precision: &str) -> Result<(), Failure> {
    shared::rt::install_interrupt_flag();
    let sc = load(scenario, method)?;
    if !json {
        eprintln!("running {} with {} ({} samples)…", sc.name, sc.method.id(), sc.samples());
    }
    let (r, samples) = run_sim_collect(&sc, precision, out)?;
    let interrupted = match &r.aborted {
        Some((_, sim::LinkError::Interrupted(s))) => Some(*s),
        _ => None,
    };
    let mut obj = report::sim_json(&sc, &r);
    obj.insert("precision".into(), serde_json::json!(precision));
    obj.insert("interrupted".into(), serde_json::json!(interrupted.is_some()));
    if let Some(dir) = out {
        // Metrics first: a failed plot never loses them.
        let p = dir.join("metrics.json");
        plant_sim::out::write_atomic(&p, (serde_json::to_string_pretty(&obj).unwrap() + "\n").as_bytes()).map_err(io("cannot write", &p))?;
        if interrupted.is_none() && !samples.is_empty() {
            let png = dir.join("trajectory.png");
            let title = format!("{} — {} ({} samples)", sc.name, sc.method.id(), samples.len());
            plant_sim::plot::trajectory_png(&png, &title, &samples).map_err(|e| Failure::Other(format!("cannot draw {}: {e}", png.display())))?;
        }
    }
    if json {
        println!("{}", serde_json::to_string(&obj).unwrap());
    } else {
        print!("{}", report::sim_summary(&sc, &r));
        if let Some(dir) = out {
            println!("  wrote              {}/trajectory.csv, metrics.json, trajectory.png", dir.display());
        }
    }
    match interrupted {
        Some(s) => Err(Failure::Interrupted(s, format!("interrupted by {} after {} samples; outputs whole", shared::rt::signal_name(s), r.metrics.samples))),
        None => Ok(()),
    }
}

fn cmd_table1(out: Option<&Path>, jobs: Option<usize>) -> Result<(), Failure> {
    let mut work = Vec::new();
    for case in 1..=3usize {
        let sc = load(&format!("case{case}"), None)?;
        for m in Method::ALL {
            work.push((case, m, sc.clone().with_method(m)));
        }
    }
    let total = work.len();
    let jobs = jobs.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)).clamp(1, total);
    eprintln!("table1: {total} runs (3 cases × 3 methods, 120 s each) on {jobs} thread(s)");
    let queue = std::sync::Mutex::new(work.into_iter());
    let done = std::sync::atomic::AtomicUsize::new(0);
    let results = std::sync::Mutex::new(Vec::new());
    let t0 = std::time::Instant::now();
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| loop {
                let next = queue.lock().unwrap().next();
                let Some((case, m, sc)) = next else { break };
                let r = run_sim(&sc, "f64", None);
                let i = done.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
                match r {
                    Ok(r) => {
                        eprintln!(
                            "  [{i}/{total}] case{case} {:<14} mean δ {:.4} m  SSCS {:.3}e7 N²  ({:.0} ms)",
                            m.id(),
                            r.metrics.mean_distance_error_m,
                            r.metrics.sscs_n2 / 1e7,
                            r.wall_time_s * 1e3
                        );
                        results.lock().unwrap().push(Ok((case, m, r.metrics)));
                    }
                    Err(e) => results.lock().unwrap().push(Err(e)),
                }
            });
        }
    });
    let mut ok = Vec::new();
    for r in results.into_inner().unwrap() {
        ok.push(r?);
    }
    ok.sort_by_key(|(c, m, _)| (*c, m.code()));
    let (md, js) = report::table1(&ok);
    println!("Table 1 (ours beside the paper's; {:.1} s wall)\n", t0.elapsed().as_secs_f64());
    print!("{md}");
    if let Some(dir) = out {
        std::fs::create_dir_all(dir).map_err(io("cannot create", dir))?;
        let p = dir.join("table1.md");
        std::fs::write(&p, &md).map_err(io("cannot write", &p))?;
        let p = dir.join("table1.json");
        std::fs::write(&p, serde_json::to_string_pretty(&js).unwrap() + "\n").map_err(io("cannot write", &p))?;
        println!("\nwrote {}/table1.md, {}/table1.json", dir.display(), dir.display());
    }
    Ok(())
}

fn cmd_hil(h: &RunArgs, connect_timeout_s: f64, spawn: Option<PathBuf>) -> ExitCode {
    use plant_sim::hil::{HilArgs, HilFailure};
    let r = (|| {
        let sc = load(&h.scenario, h.method).map_err(|f| match f {
            Failure::Rejected(m) => HilFailure::Rejected(m),
            Failure::Interrupted(s, m) => HilFailure::Interrupted(s, m),
            Failure::Output(m) => HilFailure::Output(m),
            Failure::Other(m) => HilFailure::Other(m),
        })?;
        plant_sim::hil::run(HilArgs {
            scenario: sc,
            mode: h.mode,
            transport: h.transport,
            wait: h.wait.wait(),
            deadline_us: h.deadline_us,
            hold_misses: h.hold_misses,
            peer_timeout_ms: h.peer_timeout_ms,
            spawn,
            run_id: h.run_id.clone(),
            bind: h.bind.clone(),
            spin_us: h.spin_us,
            precision: h.precision.id().to_string(),
            out: h.out.clone(),
            json: h.json,
            connect_timeout_s,
            max_misses: h.max_misses,
            max_failsafe_s: h.max_failsafe_s,
        })
    })();
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            let what = match f {
                HilFailure::Rejected(_) => "scenario rejected: ",
                _ => "",
            };
            eprintln!("error: {what}{}", f.message());
            ExitCode::from(f.code())
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match &cli.cmd {
        Cmd::Sim { scenario, method, out, json, precision } => cmd_sim(scenario, *method, out.as_deref(), *json, precision.id()),
        Cmd::Table1 { out, jobs } => cmd_table1(out.as_deref(), *jobs),
        Cmd::Mcu { json, steps } => plant_sim::mcu::cmd(*json, *steps).map_err(Failure::Other),
        Cmd::Jitter(a) => return plant_sim::jitter::cmd(a),
        Cmd::Hil { run, controller_bin, connect_timeout_s } => {
            return cmd_hil(run, *connect_timeout_s, Some(plant_sim::hil::controller_bin(controller_bin.as_deref())));
        }
        Cmd::Serve { run, connect_timeout_s } => return cmd_hil(run, *connect_timeout_s, None),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Rejected(m)) => {
            eprintln!("error: scenario rejected: {m}");
            ExitCode::from(exit::SCENARIO_REJECTED)
        }
        Err(Failure::Interrupted(s, m)) => {
            eprintln!("plant-sim: {m}");
            ExitCode::from(shared::rt::signal_exit_code(s))
        }
        Err(Failure::Output(m)) => {
            eprintln!("error: {m}");
            ExitCode::from(exit::OUTPUT_FAILED)
        }
        Err(Failure::Other(m)) => {
            eprintln!("error: {m}");
            ExitCode::from(exit::FAILURE)
        }
    }
}
