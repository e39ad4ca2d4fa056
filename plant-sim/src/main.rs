//! `plant-sim`: run scenarios, reproduce Table 1.
//!
//! Exit codes: 0 success, 2 rejected scenario (message on stderr names the
//! key), 1 any other failure.

use clap::{Parser, Subcommand};
use controller::Method;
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
        /// Override the scenario's method (fteso-ftc-pam | fteso-ftc | li2019).
        #[arg(long)]
        method: Option<String>,
        /// Write DIR/trajectory.csv and DIR/metrics.json.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print exactly one JSON object on stdout.
        #[arg(long)]
        json: bool,
        /// Controller scalar precision.
        #[arg(long, default_value = "f64", value_parser = ["f64", "f32"])]
        precision: String,
    },
    /// Two processes over iceoryx2: spawn the controller and run a scenario against it.
    Hil {
        #[command(flatten)]
        run: RunArgs,
        /// The controller binary (default: `controller` next to this executable).
        #[arg(long)]
        controller_bin: Option<PathBuf>,
        /// How long to wait for the controller to acknowledge its configuration (s).
        #[arg(long, default_value_t = 10.0)]
        connect_timeout_s: f64,
        #[command(flatten)]
        serial: SerialCli,
    },
    /// The plant side alone: waits for `controller run --run-id RUN` from another terminal.
    Serve {
        #[command(flatten)]
        run: RunArgs,
        /// How long to wait for a controller to connect (s).
        #[arg(long, default_value_t = 120.0)]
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
    #[arg(long)]
    method: Option<String>,
    /// lockstep (exact, as fast as possible) | realtime (paced on the control period).
    #[arg(long, default_value = "lockstep", value_parser = ["lockstep", "realtime"])]
    mode: String,
    /// event (iceoryx2 event notification) | busy (spin on the subscriber).
    #[arg(long, default_value = "event", value_parser = ["event", "busy"])]
    wait: String,
    /// Real-time: a command must arrive within this time after its state (µs; default half the period).
    #[arg(long)]
    deadline_us: Option<u64>,
    /// Real-time: hold the last command for this many consecutive misses, then zero thrust.
    #[arg(long, default_value_t = 3)]
    hold_misses: u32,
    /// A controller silent this long is reported dead or hung (ms).
    #[arg(long, default_value_t = 1000)]
    peer_timeout_ms: u64,
    /// Real-time pacing: sleep to the release time minus this, then spin (µs; 0 = pure clock_nanosleep).
    #[arg(long, default_value_t = 0)]
    spin_us: u64,
    /// Run id for the iceoryx2 services (default: unique per run).
    #[arg(long)]
    run_id: Option<String>,
    /// Controller precision.
    #[arg(long, default_value = "f64", value_parser = ["f64", "f32"])]
    precision: String,
    /// Write DIR/trajectory.csv and DIR/metrics.json.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print exactly one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

/// `hil --transport serial` (the controller on a serial line: QEMU or a board).
#[derive(clap::Args)]
struct SerialCli {
    /// iceoryx2 (shared memory, the `controller` process) | serial (COBS + CRC frames over a UART: `--controller qemu` or `--serial DEV`).
    #[arg(long, default_value = "iceoryx2", value_parser = ["iceoryx2", "serial"])]
    transport: String,
    /// With `--transport serial`: qemu (build and start the Cortex-M4F firmware under QEMU, its UART on a socket).
    #[arg(long, value_parser = ["qemu"])]
    controller: Option<String>,
    /// With `--transport serial`: the tty of a real controller board (e.g. /dev/ttyACM0).
    #[arg(long, conflicts_with = "controller")]
    serial: Option<String>,
    /// Baud rate of `--serial`.
    #[arg(long, default_value_t = 921_600)]
    baud: u32,
    /// With `--controller qemu`: run this firmware ELF instead of building `fw-serial`.
    #[arg(long)]
    firmware: Option<PathBuf>,
    /// Tests: flip a byte of the state frames of these samples (comma-separated).
    #[arg(long, value_delimiter = ',', hide = true)]
    inject_flip: Vec<u64>,
    /// Tests: drop these state frames.
    #[arg(long, value_delimiter = ',', hide = true)]
    inject_drop: Vec<u64>,
    /// Tests: truncate these state frames.
    #[arg(long, value_delimiter = ',', hide = true)]
    inject_truncate: Vec<u64>,
    /// Tests: send line noise before these state frames.
    #[arg(long, value_delimiter = ',', hide = true)]
    inject_garbage: Vec<u64>,
    /// Tests: send a configuration whose checksum is wrong (the controller must refuse it).
    #[arg(long, hide = true)]
    inject_bad_config: bool,
}

fn cmd_hil_serial(h: &RunArgs, connect_timeout_s: f64, s: &SerialCli) -> ExitCode {
    use plant_sim::serial::{Controller, SerialArgs};
    let controller = match (&s.controller, &s.serial) {
        (Some(_), _) => Controller::Qemu(s.firmware.clone()),
        (None, Some(dev)) => Controller::Device(dev.clone(), s.baud),
        (None, None) => {
            eprintln!("error: --transport serial needs --controller qemu or --serial DEVICE");
            return ExitCode::from(plant_sim::exit::USAGE);
        }
    };
    let sc = match load(&h.scenario, h.method.as_deref()) {
        Ok(sc) => sc,
        Err(Failure::Rejected(m)) => {
            eprintln!("error: scenario rejected: {m}");
            return ExitCode::from(2);
        }
        Err(Failure::Other(m)) => {
            eprintln!("error: {m}");
            return ExitCode::from(1);
        }
    };
    let r = plant_sim::serial::run(SerialArgs {
        scenario: sc,
        controller,
        mode: plant_sim::ipc::Mode::from_id(&h.mode).expect("clap checked"),
        wait: shared::link::Wait::from_id(&h.wait).expect("clap checked"),
        deadline_us: h.deadline_us,
        hold_misses: h.hold_misses,
        peer_timeout_ms: h.peer_timeout_ms,
        spin_us: h.spin_us,
        out: h.out.clone(),
        json: h.json,
        connect_timeout_s,
        inject: shared::link::serial::Injection {
            flip: s.inject_flip.clone(),
            drop: s.inject_drop.clone(),
            truncate: s.inject_truncate.clone(),
            garbage: s.inject_garbage.clone(),
        },
        bad_config: s.inject_bad_config,
    });
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("error: {}", f.message);
            ExitCode::from(f.code)
        }
    }
}

enum Failure {
    Rejected(String),
    Other(String),
}

impl From<ScenarioError> for Failure {
    fn from(e: ScenarioError) -> Self {
        Failure::Rejected(e.to_string())
    }
}

fn load(scenario: &str, method: Option<&str>) -> Result<Scenario, Failure> {
    let sc = Scenario::load(scenario)?;
    match method {
        None => Ok(sc),
        Some(m) => {
            let mm = Method::from_id(m).ok_or_else(|| {
                Failure::Rejected(format!("--method: `method`: unknown method `{m}` (expected one of: {})", Method::ALL.map(|m| m.id()).join(", ")))
            })?;
            Ok(sc.with_method(mm))
        }
    }
}

fn io<'a>(what: &str, p: &'a Path) -> impl Fn(std::io::Error) -> Failure + 'a {
    let what = what.to_string();
    move |e| Failure::Other(format!("{what} {}: {e}", p.display()))
}

fn run_sim(sc: &Scenario, precision: &str, out: Option<&Path>) -> Result<sim::RunResult, Failure> {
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
            let png = dir.join("trajectory.png");
            let title = format!("{} — {} ({} samples)", sc.name, sc.method.id(), plot.0.len());
            plant_sim::plot::trajectory_png(&png, &title, &plot.0).map_err(|e| Failure::Other(format!("cannot draw {}: {e}", png.display())))?;
            r
        }
        None => sim::run(sc, link.as_mut(), &mut NoHooks, MissPolicy::default(), &sim::no_clock).map_err(|e| Failure::Other(e.to_string()))?,
    };
    Ok(r)
}

fn cmd_sim(scenario: &str, method: Option<&str>, out: Option<&Path>, json: bool, precision: &str) -> Result<(), Failure> {
    let sc = load(scenario, method)?;
    if !json {
        eprintln!("running {} with {} ({} samples)…", sc.name, sc.method.id(), sc.samples());
    }
    let r = run_sim(&sc, precision, out)?;
    let mut obj = report::sim_json(&sc, &r);
    obj.insert("precision".into(), serde_json::json!(precision));
    if let Some(dir) = out {
        let p = dir.join("metrics.json");
        std::fs::write(&p, serde_json::to_string_pretty(&obj).unwrap() + "\n").map_err(io("cannot write", &p))?;
    }
    if json {
        println!("{}", serde_json::to_string(&obj).unwrap());
    } else {
        print!("{}", report::sim_summary(&sc, &r));
        if let Some(dir) = out {
            println!("  wrote              {}/trajectory.csv, trajectory.png, metrics.json", dir.display());
        }
    }
    Ok(())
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
        let sc = load(&h.scenario, h.method.as_deref()).map_err(|f| match f {
            Failure::Rejected(m) => HilFailure::Rejected(m),
            Failure::Other(m) => HilFailure::Other(m),
        })?;
        plant_sim::hil::run(HilArgs {
            scenario: sc,
            mode: plant_sim::ipc::Mode::from_id(&h.mode).expect("clap checked"),
            wait: shared::ipc::Wait::from_id(&h.wait).expect("clap checked"),
            deadline_us: h.deadline_us,
            hold_misses: h.hold_misses,
            peer_timeout_ms: h.peer_timeout_ms,
            spawn,
            run_id: h.run_id.clone(),
            spin_us: h.spin_us,
            precision: h.precision.clone(),
            out: h.out.clone(),
            json: h.json,
            connect_timeout_s,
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
        Cmd::Sim { scenario, method, out, json, precision } => cmd_sim(scenario, method.as_deref(), out.as_deref(), *json, precision),
        Cmd::Table1 { out, jobs } => cmd_table1(out.as_deref(), *jobs),
        Cmd::Mcu { json, steps } => plant_sim::mcu::cmd(*json, *steps).map_err(Failure::Other),
        Cmd::Jitter(a) => return plant_sim::jitter::cmd(a),
        Cmd::Hil { run, connect_timeout_s, serial, .. } if serial.transport == "serial" => return cmd_hil_serial(run, *connect_timeout_s, serial),
        Cmd::Hil { run, controller_bin, connect_timeout_s, .. } => {
            return cmd_hil(run, *connect_timeout_s, Some(plant_sim::hil::controller_bin(controller_bin.as_deref())));
        }
        Cmd::Serve { run, connect_timeout_s } => return cmd_hil(run, *connect_timeout_s, None),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Rejected(m)) => {
            eprintln!("error: scenario rejected: {m}");
            ExitCode::from(2)
        }
        Err(Failure::Other(m)) => {
            eprintln!("error: {m}");
            ExitCode::from(1)
        }
    }
}
