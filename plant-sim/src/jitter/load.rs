//! `--load`: a defined load (stress-ng) for the whole run, its command line
//! exact in the report with the CPU time it consumed, stopped on every path
//! out (and dying with `jitter`).

use super::*;
use std::os::unix::process::CommandExt as _;

/// The kinds of `--load`.
pub const LOAD_KINDS: [&str; 5] = ["none", "cpu", "io", "vm", "mixed"];

/// The documented command line of a load kind on a machine of `cpus`
/// online CPUs, for a run of about `run_s` seconds: stress-ng's own
/// `--timeout` is the run plus 10 minutes, a safety net should `jitter` be
/// killed with SIGKILL (it also gets SIGKILL when `jitter` dies).
pub fn load_command(kind: &str, cpus: usize, run_s: f64) -> Option<String> {
    let t = (run_s.ceil() as u64).saturating_add(600);
    let c = cpus.max(1);
    Some(match kind {
        "cpu" => format!("stress-ng --cpu {c} --timeout {t}s"),
        "io" => format!("stress-ng --io 1 --hdd 1 --hdd-bytes 64M --temp-path /tmp --timeout {t}s"),
        "vm" => format!("stress-ng --vm 1 --vm-bytes 10% --timeout {t}s"),
        "mixed" => format!("stress-ng --cpu {c} --io 1 --vm 1 --vm-bytes 10% --timeout {t}s"),
        _ => return None,
    })
}

/// The load asked for (checked before any phase).
pub(super) struct LoadPlan {
    pub(super) kind: String,
    /// The exact command line; `None` for `--load none`.
    command: Option<String>,
    /// Run by `sh -c` (`--load-cmd`) or split on spaces (the documented ones).
    shell: bool,
}

impl LoadPlan {
    pub(super) fn of(a: &JitterArgs, cpus: usize, run_s: f64) -> Result<Self, JitterError> {
        let usage = |m: String| Err(JitterError::Usage(m));
        match (a.load.as_str(), &a.load_cmd) {
            ("none", Some(_)) => usage("--load-cmd with --load none: name the kind of load the command is (--load cpu|io|vm|mixed)".into()),
            ("none", None) => Ok(Self { kind: "none".into(), command: None, shell: false }),
            (k, Some(c)) if c.trim().is_empty() => usage(format!("--load-cmd: empty (with --load {k})")),
            (k, Some(c)) => Ok(Self { kind: k.into(), command: Some(c.clone()), shell: true }),
            (k, None) => {
                if !on_path("stress-ng") {
                    return usage(format!("--load {k}: stress-ng is not on PATH (install the Debian package stress-ng)"));
                }
                let c =
                    load_command(k, cpus, run_s).ok_or_else(|| JitterError::Usage(format!("--load {k}: unknown kind (one of {})", LOAD_KINDS.join(", "))))?;
                Ok(Self { kind: k.into(), command: Some(c), shell: false })
            }
        }
    }

    /// Starts the load, waits a second for it to ramp up, checks it runs.
    pub(super) fn start(&self) -> Result<Option<RunningLoad>, JitterError> {
        let Some(c) = &self.command else { return Ok(None) };
        let mut cmd = if self.shell {
            let mut x = std::process::Command::new("sh");
            x.args(["-c", c]);
            x
        } else {
            let mut w = c.split_whitespace();
            let mut x = std::process::Command::new(w.next().unwrap_or("stress-ng"));
            x.args(w);
            x
        };
        cmd.stdin(std::process::Stdio::null()).stdout(std::process::Stdio::null()).stderr(std::process::Stdio::null()).process_group(0);
        // SAFETY: prctl is async-signal-safe; it runs in the child before exec.
        unsafe {
            cmd.pre_exec(|| {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
                Ok(())
            });
        }
        let child = cmd.spawn().map_err(|e| JitterError::Failed(format!("--load {}: cannot start {c:?}: {e}", self.kind)))?;
        let pgid = child.id() as i32;
        eprintln!("jitter: load {}: {c} (process group {pgid}); 1 s to ramp up", self.kind);
        let mut l = RunningLoad { kind: self.kind.clone(), command: c.clone(), child, pgid, done: None };
        std::thread::sleep(Duration::from_secs(1));
        if let Ok(Some(st)) = l.child.try_wait() {
            l.done = Some(Value::Null);
            return Err(JitterError::Failed(format!("--load {}: {c:?} exited at once ({st})", self.kind)));
        }
        Ok(Some(l))
    }
}

fn on_path(bin: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(bin).is_file()))
}

/// A running load (stopped when dropped).
pub(super) struct RunningLoad {
    kind: String,
    command: String,
    child: std::process::Child,
    pgid: i32,
    done: Option<Value>,
}

/// CPU time (s) of the processes of process group `pgid`, their reaped
/// children included (`/proc/PID/stat`: utime + stime + cutime + cstime).
pub(super) fn group_cpu_s(pgid: i32) -> f64 {
    // SAFETY: sysconf takes a constant.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as f64;
    let mut ticks = 0u64;
    for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(s) = std::fs::read_to_string(e.path().join("stat")) else { continue };
        let Some((_, rest)) = s.rsplit_once(')') else { continue };
        let f: Vec<&str> = rest.split_whitespace().collect();
        if f.len() > 14 && f[2].parse::<i32>().ok() == Some(pgid) {
            ticks += f[11..15].iter().filter_map(|v| v.parse::<u64>().ok()).sum::<u64>();
        }
    }
    ticks as f64 / hz
}

impl RunningLoad {
    /// Stops the load (its whole process group: SIGTERM, then SIGKILL after
    /// 3 s) and returns the report's `load` object, its CPU time read just before.
    pub(super) fn stop(&mut self) -> Value {
        if let Some(v) = &self.done {
            return v.clone();
        }
        let cpu_s = group_cpu_s(self.pgid);
        // SAFETY: signalling our own child's process group.
        unsafe { libc::kill(-self.pgid, libc::SIGTERM) };
        let t = std::time::Instant::now();
        while t.elapsed() < Duration::from_secs(3) && self.child.try_wait().ok().flatten().is_none() {
            std::thread::sleep(Duration::from_millis(20));
        }
        // SAFETY: as above; whatever of the group is left.
        unsafe { libc::kill(-self.pgid, libc::SIGKILL) };
        let _ = self.child.wait();
        let v = json!({"kind": self.kind, "command": self.command, "cpu_s": (cpu_s * 100.0).round() / 100.0});
        self.done = Some(v.clone());
        v
    }
}

impl Drop for RunningLoad {
    fn drop(&mut self) {
        self.stop();
    }
}
