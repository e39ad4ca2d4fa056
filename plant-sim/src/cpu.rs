//! Where the plant and the controller run: CPU affinity (`--cpu`,
//! `--peer-cpu` of `hil`, `serve` and `jitter`).
//!
//! A CPU number is checked before it reaches `cpu_set_t` (at most
//! [`MAX_CPUS`]; libc's `CPU_SET` would index past the set and panic), and
//! what is in effect is read back from the kernel, never assumed.
#![allow(unsafe_code)]

/// CPUs a `cpu_set_t` holds (`CPU_SETSIZE`): the largest `--cpu` is one less.
pub const MAX_CPUS: usize = libc::CPU_SETSIZE as usize;

fn cpu_set(cpus: &[usize]) -> libc::cpu_set_t {
    // SAFETY: cpu_set_t is plain old data; CPU_ZERO/CPU_SET only write inside it
    // (numbers past the set are skipped, not written).
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_ZERO(&mut set);
        for &c in cpus.iter().filter(|&&c| c < MAX_CPUS) {
            libc::CPU_SET(c, &mut set);
        }
        set
    }
}

/// Pins process `pid` (0 = the calling thread; threads and processes it
/// starts later inherit it) to `cpus`.
pub fn set_affinity(pid: i32, cpus: &[usize]) -> Result<(), String> {
    if let Some(c) = cpus.iter().find(|&&c| c >= MAX_CPUS) {
        return Err(format!("CPU {c} is past the largest a CPU set holds ({})", MAX_CPUS - 1));
    }
    let set = cpu_set(cpus);
    // SAFETY: a valid cpu_set_t of the size passed.
    let r = unsafe { libc::sched_setaffinity(pid, std::mem::size_of::<libc::cpu_set_t>(), &set) };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error().to_string())
    }
}

/// The CPUs process `pid` (0 = the calling thread) may run on, as the
/// kernel reports them (`None`: it cannot be read, e.g. the process is gone).
pub fn affinity_of(pid: i32) -> Option<Vec<usize>> {
    // SAFETY: zeroed cpu_set_t is valid; the kernel fills it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(pid, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return None;
        }
        Some((0..MAX_CPUS).filter(|&c| libc::CPU_ISSET(c, &set)).collect())
    }
}

/// The CPU the calling thread runs on now (`sched_getcpu`; `None` if unknown).
pub fn current_cpu() -> Option<usize> {
    // SAFETY: sched_getcpu has no preconditions.
    let c = unsafe { libc::sched_getcpu() };
    usize::try_from(c).ok()
}

/// The calling thread's CPUs (empty if they cannot be read).
pub fn affinity() -> Vec<usize> {
    affinity_of(0).unwrap_or_default()
}

/// The online CPUs, `0..n`.
pub fn online_cpus() -> Vec<usize> {
    // SAFETY: sysconf has no preconditions.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) }.max(1) as usize;
    (0..n).collect()
}

/// `flag c`: refused (naming the option and the online CPUs) unless CPU `c`
/// is online (`/sys/devices/system/cpu/online`, else `0..sysconf`).
pub fn check_online(flag: &str, c: usize) -> Result<(), String> {
    let online = std::fs::read_to_string("/sys/devices/system/cpu/online").ok().and_then(|t| parse_list(t.trim())).unwrap_or_else(online_cpus);
    if online.contains(&c) {
        Ok(())
    } else {
        Err(format!("{flag} {c}: CPU {c} is not online (online CPUs: {})", list(&online)))
    }
}

/// Parses a CPU list as the kernel writes one (`0-3,6`); `None` if malformed.
pub fn parse_list(s: &str) -> Option<Vec<usize>> {
    let mut out = Vec::new();
    for part in s.split(',').filter(|p| !p.is_empty()) {
        let (a, b) = match part.split_once('-') {
            Some((a, b)) => (a.parse::<usize>().ok()?, b.parse::<usize>().ok()?),
            None => {
                let a = part.parse::<usize>().ok()?;
                (a, a)
            }
        };
        if a > b || b >= MAX_CPUS {
            return None;
        }
        out.extend(a..=b);
    }
    Some(out)
}

/// Parses a `--cpu` / `--peer-cpu` value: a CPU number below [`MAX_CPUS`].
pub fn parse_cpu(s: &str) -> Result<usize, String> {
    let c: usize = s.trim().parse().map_err(|_| format!("`{s}` is not a CPU number"))?;
    if c >= MAX_CPUS {
        return Err(format!("CPU {c} is past the largest a CPU set holds ({})", MAX_CPUS - 1));
    }
    Ok(c)
}

/// A CPU list as the kernel writes one (`0-3,6`).
pub fn list(cpus: &[usize]) -> String {
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < cpus.len() {
        let mut j = i;
        while j + 1 < cpus.len() && cpus[j + 1] == cpus[j] + 1 {
            j += 1;
        }
        out.push(if j > i { format!("{}-{}", cpus[i], cpus[j]) } else { cpus[i].to_string() });
        i = j + 1;
    }
    out.join(",")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_read_like_the_kernels() {
        assert_eq!(list(&[]), "");
        assert_eq!(list(&[0]), "0");
        assert_eq!(list(&[0, 1, 2, 3, 6]), "0-3,6");
        assert_eq!(list(&[1, 3, 4]), "1,3-4");
    }

    #[test]
    fn a_cpu_past_the_set_is_an_error_not_a_panic() {
        let e = set_affinity(0, &[MAX_CPUS + 5000]).unwrap_err();
        assert!(e.contains("past the largest"), "{e}");
        // And the set itself skips it.
        let _ = cpu_set(&[usize::MAX]);
    }

    #[test]
    fn affinity_reads_back_what_was_set() {
        // In a thread of its own, so the test harness's threads keep theirs.
        std::thread::spawn(|| {
            let cpus = affinity();
            assert!(!cpus.is_empty());
            let c = cpus[0];
            set_affinity(0, &[c]).unwrap();
            assert_eq!(affinity(), vec![c]);
        })
        .join()
        .unwrap();
    }
}
