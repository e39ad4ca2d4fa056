//! Helpers for tests of the simulator, used by its own integration tests
//! (`sim/tests/`) and the workspace's (`tests/support` re-exports them):
//! scenarios ([`builtin`], [`parse`], [`parse_ok`], [`reject`],
//! [`short_scenario`] — a few seconds of Case 3 with overrides, so tests
//! that do not need 120 s stay fast), closed-loop runs in this process
//! ([`run`] collects every sample, [`run_to_csv`] writes the CLI's
//! `trajectory.csv`), and [`TempDir`], a self-deleting scratch directory.

use crate::closed_loop::{self as sim, CsvHooks, InProcess, MissPolicy, RunResult, Sample};
use crate::log::CsvLog;
use crate::scenario::{Scenario, ScenarioError};
use shared::Real;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// The root of the workspace (where the root `Cargo.toml` is).
pub fn workspace_root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("sim/ lies in the workspace")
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
pub use sim::Collect;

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

/// Largest absolute element-wise difference of two equally long slices.
pub fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// `trajectory.csv`'s header before issue 22 added the measurement and
/// delivered-force columns at the end of each row (46 columns).
pub const IDEAL_HEADER: &str = "t,eta0,eta1,eta2,eta3,eta4,eta5,nu0,nu1,nu2,nu3,nu4,nu5,eta_d0,eta_d1,eta_d2,eta_d3,eta_d4,eta_d5,\
u1,u2,u3,u4,u5,u6,u7,u8,z2hat0,z2hat1,z2hat2,z2hat3,z2hat4,z2hat5,status,link,release_lateness_us,round_trip_us,\
z2true0,z2true1,z2true2,z2true3,z2true4,z2true5,vc0,vc1,vc2";

/// A `trajectory.csv` cut back to the columns of [`IDEAL_HEADER`]: each
/// line's first 46 comma-separated fields, every byte of them kept (the
/// pinned checksums are computed over this, so they guard every digit of
/// today's columns whatever columns later issues append).
pub fn cut_to_ideal_columns(csv: &[u8]) -> Vec<u8> {
    let n = IDEAL_HEADER.split(',').count();
    let mut out = Vec::with_capacity(csv.len());
    for line in csv.split_inclusive(|b| *b == b'\n') {
        let body = line.strip_suffix(b"\n").unwrap_or(line);
        let mut fields = 0;
        let end = body
            .iter()
            .position(|b| {
                if *b == b',' {
                    fields += 1;
                }
                fields == n
            })
            .unwrap_or(body.len());
        out.extend_from_slice(&body[..end]);
        if line.ends_with(b"\n") {
            out.push(b'\n');
        }
    }
    out
}
