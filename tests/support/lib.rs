//! Shared helpers for the workspace-level integration tests in `tests/`.
//!
//! - scenarios: [`builtin`], [`parse`], [`parse_ok`], [`reject`], and
//!   [`short_scenario`] (a few seconds of Case 3 with overrides) so tests
//!   that do not need 120 s stay fast;
//! - closed-loop runs in this process: [`run`] collects every logged
//!   [`Sample`] and the [`RunResult`]; [`run_to_csv`] writes the same
//!   `trajectory.csv` the CLI writes;
//! - [`TempDir`], a self-deleting scratch directory;
//! - [`plant_sim_bin`], the `plant-sim` binary of *this* build (same target
//!   directory and profile as the running test), built on first use;
//! - the command line: [`plant_sim`] (run it, stdin closed), [`hil`] /
//!   [`hil_with`] (`plant-sim hil … --controller-bin …` as a `Command`) and
//!   [`json_of`] (the one JSON object a `--json` run prints: one rule for
//!   every test, exactly one non-empty line on stdout).

use plant_sim::log::CsvLog;
use plant_sim::scenario::{Scenario, ScenarioError};
use plant_sim::sim::{self, CsvHooks, InProcess, MissPolicy, RunResult, Sample};
use shared::Real;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;

/// The root of the workspace (where the root `Cargo.toml` is).
pub fn workspace_root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A built-in scenario (`case1`, `case2`, `case3`).
pub fn builtin(name: &str) -> Scenario {
    Scenario::load(name).unwrap_or_else(|e| panic!("built-in {name} rejected: {e}"))
}

/// Parses scenario text (source `test.toml`, no base directory).
pub fn parse(text: &str) -> Result<Scenario, ScenarioError> {
    Scenario::from_str(text, "test.toml", None)
}

/// Parses scenario text that must be accepted.
#[track_caller]
pub fn parse_ok(text: &str) -> Scenario {
    parse(text).unwrap_or_else(|e| panic!("scenario rejected: {e}\n--- text ---\n{text}"))
}

/// Parses scenario text that must be rejected; returns the error.
#[track_caller]
pub fn reject(text: &str) -> ScenarioError {
    match parse(text) {
        Ok(_) => panic!("scenario accepted but should be rejected:\n{text}"),
        Err(e) => e,
    }
}

/// Scenario text: Case 3 defaults, `duration_s` seconds, then `extra` (top-level
/// keys first, tables after, as TOML requires).
pub fn short_text(duration_s: f64, extra: &str) -> String {
    format!("name = \"short\"\nduration_s = {duration_s:?}\n{extra}\n")
}

/// A validated short scenario (see [`short_text`]).
#[track_caller]
pub fn short_scenario(duration_s: f64, extra: &str) -> Scenario {
    parse_ok(&short_text(duration_s, extra))
}

/// Hooks that keep every sample (the library's own collector).
pub use plant_sim::sim::Collect;

/// A finished in-process run: every sample and the result.
pub struct Run {
    /// One entry per control sample, `k = 0 … N-1`.
    pub samples: Vec<Sample>,
    /// Metrics, misses, wall time.
    pub result: RunResult,
}

/// Runs a scenario in-process with the controller at precision `T`.
pub fn run<T: Real>(sc: &Scenario) -> Run {
    let mut link = InProcess::<T>::new(sc).expect("controller accepts the scenario's configuration");
    let mut hooks = Collect::default();
    let result = sim::run(sc, &mut link, &mut hooks, MissPolicy::default(), &sim::no_clock).expect("in-process run");
    assert!(result.aborted.is_none(), "in-process run aborted: {:?}", result.aborted);
    Run { samples: hooks.0, result }
}

/// Runs a scenario in-process (f64 controller) writing `path` with [`CsvLog`].
pub fn run_to_csv(sc: &Scenario, path: &Path) -> RunResult {
    let mut link = InProcess::<f64>::new(sc).expect("controller accepts the scenario's configuration");
    let mut hooks = CsvHooks(CsvLog::create(path).expect("create csv"));
    let r = sim::run(sc, &mut link, &mut hooks, MissPolicy::default(), &sim::no_clock).expect("in-process run");
    hooks.0.flush().expect("flush csv");
    r
}

/// A scratch directory under the system temp dir, removed on drop.
pub struct TempDir(PathBuf);

impl TempDir {
    /// Creates a fresh, empty directory.
    pub fn new(tag: &str) -> Self {
        static N: AtomicU64 = AtomicU64::new(0);
        let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0);
        let p = std::env::temp_dir().join(format!("odin-ftc-{tag}-{}-{}-{nanos}", std::process::id(), N.fetch_add(1, Ordering::SeqCst)));
        std::fs::create_dir_all(&p).expect("create temp dir");
        TempDir(p)
    }
    /// Its path.
    pub fn path(&self) -> &Path {
        &self.0
    }
    /// A path inside it.
    pub fn join(&self, p: impl AsRef<Path>) -> PathBuf {
        self.0.join(p)
    }
    /// Writes a file inside it and returns the file's path.
    pub fn write(&self, rel: impl AsRef<Path>, text: &str) -> PathBuf {
        let p = self.0.join(rel);
        if let Some(d) = p.parent() {
            std::fs::create_dir_all(d).expect("create dirs");
        }
        std::fs::write(&p, text).expect("write file");
        p
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The `plant-sim` binary of the build running this test.
///
/// `CARGO_BIN_EXE_plant-sim` only exists for `plant-sim`'s own integration
/// tests, and `cargo test --workspace` does not build the binary for the root
/// package's tests. So the first call runs `cargo build --workspace --bins
/// --tests` into the same target directory and profile as this test
/// executable (`<target>/<profile>/deps/<test>-<hash>`, or
/// `<target>/<triple>/<profile>/deps/…` for a cross build). That is the
/// feature set of `cargo test --workspace` (and of `.ci/run`'s build step),
/// so under the README's test command it is a no-op: building `-p plant-sim`
/// or `-p controller` alone would resolve other features and compile both
/// binaries (and `shared` with Zenoh under them) a second time.
pub fn plant_sim_bin() -> PathBuf {
    workspace_bins().join(format!("plant-sim{}", std::env::consts::EXE_SUFFIX))
}

/// The `controller` process binary of the build running this test (see
/// [`plant_sim_bin`]; the workspace builds it with the `ipc` feature).
pub fn controller_bin() -> PathBuf {
    workspace_bins().join(format!("controller{}", std::env::consts::EXE_SUFFIX))
}

/// Builds the workspace's binaries once per test process; their directory.
fn workspace_bins() -> PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = build_workspace_bins();
        for b in ["plant-sim", "controller"] {
            let bin = dir.join(format!("{b}{}", std::env::consts::EXE_SUFFIX));
            assert!(bin.is_file(), "{b} binary not found at {} after the workspace build", bin.display());
        }
        dir
    })
    .clone()
}

fn build_workspace_bins() -> PathBuf {
    {
        let exe = std::env::current_exe().expect("current_exe");
        let profile_dir = exe.parent().and_then(Path::parent).expect("test exe lives in <profile>/deps").to_path_buf();
        let profile = profile_dir.file_name().and_then(|s| s.to_str()).expect("profile dir name").to_string();
        let above = profile_dir.parent().expect("target dir");
        // Cargo tags the target directory root with CACHEDIR.TAG.
        let (target_dir, triple) = match above.parent() {
            Some(pp) if !above.join("CACHEDIR.TAG").exists() && pp.join("CACHEDIR.TAG").exists() => {
                (pp.to_path_buf(), above.file_name().and_then(|s| s.to_str()).map(String::from))
            }
            _ => (above.to_path_buf(), None),
        };
        let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
        let mut cmd = Command::new(cargo);
        cmd.arg("build")
            .arg("--quiet")
            .arg("--manifest-path")
            .arg(workspace_root().join("Cargo.toml"))
            .args(["--workspace", "--bins", "--tests"])
            .env("CARGO_TARGET_DIR", &target_dir);
        match profile.as_str() {
            "debug" => {}
            "release" => {
                cmd.arg("--release");
            }
            other => {
                cmd.args(["--profile", other]);
            }
        }
        if let Some(t) = &triple {
            cmd.args(["--target", t]);
        }
        // Captured, so that compiler warnings do not clutter the test output;
        // shown if the build fails.
        let out = cmd.output().unwrap_or_else(|e| panic!("run cargo build --workspace --bins --tests: {e}"));
        assert!(out.status.success(), "cargo build --workspace --bins --tests failed ({}):\n{}", out.status, String::from_utf8_lossy(&out.stderr));
        profile_dir
    }
}

/// Largest absolute element-wise difference of two equally long slices.
pub fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// Waits for `child` to exit, at most `limit`, and returns its output and how
/// long the wait took (to 2 ms). If it is still running after `limit`, it is
/// killed and reaped and the test fails with its stderr so far: a hung
/// process fails its test, never the whole suite.
pub fn wait_with_timeout(mut child: std::process::Child, limit: std::time::Duration) -> (std::process::Output, std::time::Duration) {
    let t = std::time::Instant::now();
    loop {
        match child.try_wait() {
            Ok(Some(_)) => return (child.wait_with_output().expect("collect the child's output"), t.elapsed()),
            Ok(None) if t.elapsed() > limit => {
                let _ = child.kill();
                let out = child.wait_with_output().expect("reap the killed child");
                panic!("process still running after {limit:?}; killed. Its stderr:\n{}", String::from_utf8_lossy(&out.stderr));
            }
            Ok(None) => std::thread::sleep(std::time::Duration::from_millis(2)),
            Err(e) => panic!("waiting for the child: {e}"),
        }
    }
}

/// Runs `plant-sim ARGS` of this build (stdin closed) to its end.
pub fn plant_sim(args: &[&str]) -> Output {
    Command::new(plant_sim_bin()).args(args).stdin(Stdio::null()).output().expect("run plant-sim")
}

/// `plant-sim hil ARGS --controller-bin <this build's controller>` (stdin
/// closed), to be run or spawned by the caller.
pub fn hil(args: &[&str]) -> Command {
    hil_with(&plant_sim_bin(), &controller_bin(), args)
}

/// [`hil`] with other binaries (an older build under attack, say).
pub fn hil_with(plant_sim: &Path, controller: &Path, args: &[&str]) -> Command {
    let mut c = Command::new(plant_sim);
    c.arg("hil").args(args).arg("--controller-bin").arg(controller).stdin(Stdio::null());
    c
}

/// The JSON object of a `--json` run: stdout must be exactly one non-empty
/// line, a JSON value (the README's promise); panics showing stdout and
/// stderr otherwise.
pub fn json_of(out: &Output) -> serde_json::Value {
    let s = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = s.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "expected exactly one JSON line on stdout, got:\n{s}\nstderr:\n{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_str(lines[0]).unwrap_or_else(|e| panic!("not JSON ({e}): {}\nstderr:\n{}", lines[0], String::from_utf8_lossy(&out.stderr)))
}
