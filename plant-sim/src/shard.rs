//! Shards of a study (`montecarlo`/`sweep --shard K/N`) and what makes them
//! one study (`plant-sim merge`).
//!
//! A study's runs go in lane groups (a group of up to [`crate::montecarlo::GROUP`]
//! seeds of one scenario point, every method stepped together); shard `K` of
//! `N` runs the contiguous block of groups `⌊G(K−1)/N⌋ .. ⌊GK/N⌋` of the `G`
//! groups, so run `i` is the same run (same seed, same bits) whatever the
//! sharding. `--shard auto` reads `K` and `N` from the cluster engine:
//! Slurm job arrays (`SLURM_ARRAY_TASK_ID` − `SLURM_ARRAY_TASK_MIN` + 1 of
//! `SLURM_ARRAY_TASK_COUNT`) or a Kubernetes Indexed Job
//! (`JOB_COMPLETION_INDEX` + 1 of `JOB_COMPLETIONS`, which the Job's template
//! sets to its `completions`).

use serde_json::{json, Value};
use sim::scenario::Scenario;

/// The block `[g0, g1)` of `groups` lane groups that shard `k` (1-based) of `n` runs.
pub fn block(groups: usize, k: usize, n: usize) -> (usize, usize) {
    (groups * (k - 1) / n, groups * k / n)
}

/// Parses `--shard K/N` or `--shard auto` (`env` reads the environment) for a
/// study of `groups` lane groups; the message names the option and the reason.
pub fn parse(s: &str, groups: usize, env: &dyn Fn(&str) -> Option<String>) -> Result<(usize, usize), String> {
    let (k, n) = if s.trim() == "auto" {
        from_env(env)?
    } else {
        let Some((k, n)) = s.split_once('/') else {
            return Err(format!("--shard {s}: expected K/N (1 ≤ K ≤ N) or auto"));
        };
        let num = |x: &str, what: &str| x.trim().parse::<usize>().map_err(|_| format!("--shard {s}: {what} `{x}` is not a whole number"));
        (num(k, "K")?, num(n, "N")?)
    };
    if n == 0 || k == 0 || k > n {
        return Err(format!("--shard {s}: K/N = {k}/{n} needs 1 ≤ K ≤ N"));
    }
    if n > groups {
        return Err(format!(
            "--shard {s}: {n} shards of a study of {groups} lane group(s) (runs go in groups of up to {} seeds of one point): at most {groups}",
            crate::montecarlo::GROUP
        ));
    }
    Ok((k, n))
}

fn from_env(env: &dyn Fn(&str) -> Option<String>) -> Result<(usize, usize), String> {
    let num = |name: &str| -> Result<Option<usize>, String> {
        match env(name) {
            None => Ok(None),
            Some(v) => v.trim().parse::<usize>().map(Some).map_err(|_| format!("--shard auto: {name}={v} is not a whole number")),
        }
    };
    if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
        let count = num("SLURM_ARRAY_TASK_COUNT")?.ok_or("--shard auto: SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not")?;
        let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
        if id < min {
            return Err(format!("--shard auto: SLURM_ARRAY_TASK_ID {id} is below SLURM_ARRAY_TASK_MIN {min}"));
        }
        return Ok((id - min + 1, count));
    }
    if let Some(i) = num("JOB_COMPLETION_INDEX")? {
        let count = num("JOB_COMPLETIONS")?.ok_or("--shard auto: JOB_COMPLETION_INDEX is set but JOB_COMPLETIONS (the Job's completions) is not")?;
        return Ok((i + 1, count));
    }
    Err("--shard auto: neither SLURM_ARRAY_TASK_ID (a Slurm job array) nor JOB_COMPLETION_INDEX (a Kubernetes Indexed Job) is set".into())
}

/// The digest of a resolved scenario (FNV-1a 64 of its TOML, every key filled in): two shards merge only if theirs agree.
pub fn digest(sc: &Scenario) -> String {
    let h = sc.to_toml().bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3));
    format!("{h:016x}")
}

impl crate::montecarlo::ShardOf {
    /// The `shard` object of a shard's JSON.
    pub fn json(&self) -> Value {
        json!({"k": self.k, "n": self.n, "first_run": self.first, "end_run": self.end, "total_runs": self.total})
    }
    /// The inverse of [`crate::montecarlo::ShardOf::json`].
    pub fn from_json(v: &Value) -> Option<Self> {
        let u = |k: &str| v.get(k)?.as_u64().map(|x| x as usize);
        Some(Self { k: u("k")?, n: u("n")?, first: u("first_run")?, end: u("end_run")?, total: u("total_runs")? })
    }
}

/// Checks that the shards `(name, first, end, total)` cover `0..total` once
/// each: overlaps and missing runs are named.
pub fn check_cover(parts: &mut [(String, usize, usize, usize)]) -> Result<usize, String> {
    let Some(total) = parts.first().map(|p| p.3) else { return Err("no shards given".into()) };
    if let Some(p) = parts.iter().find(|p| p.3 != total) {
        return Err(format!("{} is a shard of a study of {} runs, {} of {total}", p.0, p.3, parts[0].0));
    }
    parts.sort_by_key(|p| (p.1, p.2));
    let mut at = 0;
    let mut last = String::from("the start");
    for p in parts.iter() {
        if p.1 < at {
            return Err(format!("{} (runs {}..{}) overlaps {last} (runs up to {})", p.0, p.1, p.2, at));
        }
        if p.1 > at {
            return Err(format!("runs {at}..{} are missing (between {last} and {})", p.1, p.0));
        }
        at = p.2;
        last = p.0.clone();
    }
    if at < total {
        return Err(format!("runs {at}..{total} are missing (after {last}): the study has {total} runs"));
    }
    Ok(total)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_cover_every_group_once() {
        for groups in 1..20 {
            for n in 1..=groups {
                let mut at = 0;
                for k in 1..=n {
                    let (a, b) = block(groups, k, n);
                    assert_eq!(a, at);
                    assert!(b > a, "{groups} groups, {k}/{n}: empty");
                    at = b;
                }
                assert_eq!(at, groups);
            }
        }
    }

    #[test]
    fn bad_shards_are_named() {
        let none = |_: &str| None;
        for bad in ["3/2", "0/0", "0/2", "1/0", "x/2", "2", "1/9"] {
            let e = parse(bad, 8, &none).unwrap_err();
            assert!(e.starts_with(&format!("--shard {bad}:")), "{bad}: {e}");
        }
        assert_eq!(parse("2/3", 8, &none), Ok((2, 3)));
        assert!(parse("auto", 8, &none).unwrap_err().contains("SLURM_ARRAY_TASK_ID"));
    }

    #[test]
    fn auto_reads_slurm_and_kubernetes() {
        let slurm = |k: &str| match k {
            "SLURM_ARRAY_TASK_ID" => Some("3".into()),
            "SLURM_ARRAY_TASK_COUNT" => Some("4".into()),
            "SLURM_ARRAY_TASK_MIN" => Some("0".into()),
            _ => None,
        };
        assert_eq!(parse("auto", 8, &slurm), Ok((4, 4)));
        let k8s = |k: &str| match k {
            "JOB_COMPLETION_INDEX" => Some("0".into()),
            "JOB_COMPLETIONS" => Some("2".into()),
            _ => None,
        };
        assert_eq!(parse("auto", 8, &k8s), Ok((1, 2)));
    }

    #[test]
    fn a_cover_with_a_gap_or_an_overlap_is_refused_by_name() {
        let p = |n: &str, a, b| (n.to_string(), a, b, 12);
        assert_eq!(check_cover(&mut [p("b", 4, 12), p("a", 0, 4)]), Ok(12));
        assert!(check_cover(&mut [p("a", 0, 4), p("c", 8, 12)]).unwrap_err().contains("runs 4..8 are missing"));
        assert!(check_cover(&mut [p("a", 0, 8), p("b", 4, 12)]).unwrap_err().contains("b (runs 4..12) overlaps a"));
        assert!(check_cover(&mut [p("a", 0, 4)]).unwrap_err().contains("runs 4..12 are missing"));
    }
}
