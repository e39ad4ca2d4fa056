//! `plant-sim merge DIR… --out DIR`: the shards of one `montecarlo` or
//! `sweep` back into the files of one unsharded run.
//!
//! Every statistic is recomputed from the per-run metrics (`montecarlo.json`'s
//! `per_run`, `sweep.csv`), never from shard means, so the result equals the
//! unsharded run's files except their provenance. Shards of different
//! scenarios (digest), methods, axes, seeds, tool versions or commits, shards
//! that overlap and runs that are missing are refused, naming them (exit 15,
//! `MERGE_REFUSED`).

use crate::montecarlo::{Ensemble, ShardOf};
use crate::sweep::Sweep;
use controller::Method;
use serde_json::Value;
use sim::metrics::Metrics;
use std::path::{Path, PathBuf};

/// Why a merge failed.
#[derive(Debug)]
pub enum MergeError {
    /// The shards do not make one study (exit 15).
    Refused(String),
    /// An output could not be written (exit 10).
    Output(String),
}

fn refuse<T>(m: String) -> Result<T, MergeError> {
    Err(MergeError::Refused(m))
}

struct Shard {
    dir: PathBuf,
    json: Value,
    part: ShardOf,
}

impl Shard {
    fn name(&self) -> String {
        self.dir.display().to_string()
    }
}

fn read(dir: &Path, file: &str) -> Result<Shard, MergeError> {
    let p = dir.join(file);
    let text = std::fs::read_to_string(&p).or_else(|e| refuse(format!("{}: {e}", p.display())))?;
    let json: Value = serde_json::from_str(&text).or_else(|e| refuse(format!("{}: not JSON: {e}", p.display())))?;
    let part = match json.get("shard") {
        Some(s) => ShardOf::from_json(s).ok_or_else(|| MergeError::Refused(format!("{}: `shard` is not k, n, first_run, end_run, total_runs", p.display())))?,
        // An unsharded run is shard 1/1 of itself (its size set by the caller).
        None => ShardOf { k: 1, n: 1, first: 0, end: 0, total: 0 },
    };
    Ok(Shard { dir: dir.to_path_buf(), json, part })
}

/// The keys every shard must agree on, with what they mean in a message.
const SAME: [(&str, &str); 3] = [("scenario_digest", "scenario"), ("scenario", "scenario name"), ("base_seed", "base seed")];

/// A value in a message: at most 120 characters of its JSON.
fn short(v: &Value) -> String {
    let s = v.to_string();
    if s.chars().count() > 120 {
        format!("{}…", s.chars().take(120).collect::<String>())
    } else {
        s
    }
}

/// The method ids of a shard (`methods` is a list in sweep.json, an object keyed by id in montecarlo.json).
fn method_ids(v: &Value) -> Value {
    match v {
        Value::Object(o) => Value::Array(o.keys().map(|k| Value::String(k.clone())).collect()),
        v => v.clone(),
    }
}

fn agree(shards: &[Shard], extra: &[(&str, &str)]) -> Result<(), MergeError> {
    let a = &shards[0];
    for s in &shards[1..] {
        for (k, what) in SAME.iter().chain(extra) {
            if s.json[k] != a.json[k] {
                return refuse(format!(
                    "{} and {} are shards of different studies: their {what} differ ({k}: {} vs {})",
                    a.name(),
                    s.name(),
                    short(&a.json[k]),
                    short(&s.json[k])
                ));
            }
        }
        let (ma, ms) = (method_ids(&a.json["methods"]), method_ids(&s.json["methods"]));
        if ma != ms {
            return refuse(format!(
                "{} and {} are shards of different studies: they ran different methods ({} vs {})",
                a.name(),
                s.name(),
                short(&ma),
                short(&ms)
            ));
        }
        for (k, what) in [("version", "tool versions"), ("git_commit", "commits")] {
            if s.json["provenance"][k] != a.json["provenance"][k] {
                return refuse(format!(
                    "{} and {} were made by different {what} ({} vs {}): a merge of them would not be one study",
                    a.name(),
                    s.name(),
                    short(&a.json["provenance"][k]),
                    short(&s.json["provenance"][k])
                ));
            }
        }
        if s.part.n != a.part.n {
            return refuse(format!("{} is shard {}/{}, {} is shard {}/{}: different shardings", a.name(), a.part.k, a.part.n, s.name(), s.part.k, s.part.n));
        }
    }
    let mut cover: Vec<(String, usize, usize, usize)> = shards.iter().map(|s| (s.name(), s.part.first, s.part.end, s.part.total)).collect();
    crate::shard::check_cover(&mut cover).map_err(MergeError::Refused)?;
    Ok(())
}

fn methods_of(v: &Value, name: &str) -> Result<Vec<Method>, MergeError> {
    let ids: Vec<&str> = match v {
        Value::Array(a) => a.iter().filter_map(Value::as_str).collect(),
        Value::Object(o) => o.keys().map(String::as_str).collect(),
        _ => Vec::new(),
    };
    ids.iter().map(|id| Method::from_id(id).ok_or_else(|| MergeError::Refused(format!("{name}: unknown method {id}")))).collect()
}

/// Merges the shard directories `dirs` into `out`; returns what was written.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<String, MergeError> {
    if dirs.is_empty() {
        return refuse("no shard directories given".into());
    }
    let kinds: Vec<(bool, bool)> = dirs.iter().map(|d| (d.join("montecarlo.json").is_file(), d.join("sweep.json").is_file())).collect();
    if let Some((d, _)) = dirs.iter().zip(&kinds).find(|(_, k)| !k.0 && !k.1) {
        return refuse(format!("{}: neither montecarlo.json nor sweep.json (not the output of a montecarlo or sweep shard)", d.display()));
    }
    if kinds.iter().all(|k| k.1) {
        merge_sweep(dirs, out)
    } else if kinds.iter().all(|k| k.0 && !k.1) {
        merge_montecarlo(dirs, out)
    } else {
        refuse("the directories mix montecarlo and sweep shards".into())
    }
}

fn merge_montecarlo(dirs: &[PathBuf], out: &Path) -> Result<String, MergeError> {
    let mut shards = Vec::new();
    for d in dirs {
        let mut s = read(d, "montecarlo.json")?;
        if s.json.get("shard").is_none() {
            let n = s.json["per_run"].as_array().map_or(0, Vec::len);
            s.part = ShardOf { k: 1, n: 1, first: 0, end: n, total: n };
        }
        shards.push(s);
    }
    agree(&shards, &[])?;
    shards.sort_by_key(|s| s.part.first);
    let a = &shards[0];
    let methods = methods_of(&a.json["methods"], &a.name())?;
    // `methods` is an object (sorted keys): the run order is per_run's.
    let order: Vec<Method> = match a.json["per_run"].as_array().and_then(|r| r.first()) {
        Some(Value::Object(o)) => o.keys().filter(|k| *k != "seed").filter_map(|k| Method::from_id(k)).collect(),
        _ => methods.clone(),
    };
    let order = table_order(&order);
    let mut runs = Vec::new();
    for s in &shards {
        let per = s.json["per_run"].as_array().cloned().unwrap_or_default();
        if per.len() != s.part.end - s.part.first {
            return refuse(format!("{}: holds {} runs, its shard says {}..{}", s.name(), per.len(), s.part.first, s.part.end));
        }
        for (i, r) in per.iter().enumerate() {
            let want = a.json["base_seed"].as_u64().unwrap_or(0) + (s.part.first + i) as u64;
            if r["seed"].as_u64() != Some(want) {
                return refuse(format!("{}: run {} has seed {}, expected {want}", s.name(), s.part.first + i, r["seed"]));
            }
            let row: Option<Vec<Metrics>> = order.iter().map(|m| r[m.id()].as_object().and_then(Metrics::from_json)).collect();
            runs.push(row.ok_or_else(|| MergeError::Refused(format!("{}: run {} lacks a method's metrics", s.name(), s.part.first + i)))?);
        }
    }
    let e = Ensemble {
        scenario: a.json["scenario"].as_str().unwrap_or("").to_string(),
        base_seed: a.json["base_seed"].as_u64().unwrap_or(0),
        methods: order,
        runs,
        shard: None,
        digest: a.json["scenario_digest"].as_str().unwrap_or("").to_string(),
    };
    e.write(out).map_err(MergeError::Output)?;
    Ok(format!("merged {} shard(s) of montecarlo {} ({} runs × {} methods) into {}", shards.len(), e.scenario, e.runs.len(), e.methods.len(), out.display()))
}

/// Methods in the order of the method table (how `montecarlo` and `sweep` run them).
pub fn table_order(ms: &[Method]) -> Vec<Method> {
    Method::ALL.into_iter().filter(|m| ms.contains(m)).collect()
}

fn merge_sweep(dirs: &[PathBuf], out: &Path) -> Result<String, MergeError> {
    let shards = dirs.iter().map(|d| read(d, "sweep.json")).collect::<Result<Vec<_>, _>>()?;
    let mut shards: Vec<Shard> = shards
        .into_iter()
        .map(|mut s| {
            if s.json.get("shard").is_none() {
                let n = s.json["points"].as_array().map_or(0, Vec::len) * s.json["runs_per_point"].as_u64().unwrap_or(0) as usize;
                s.part = ShardOf { k: 1, n: 1, first: 0, end: n, total: n };
            }
            s
        })
        .collect();
    agree(&shards, &[("axes", "axes"), ("runs_per_point", "seeds per point")])?;
    shards.sort_by_key(|s| s.part.first);
    let a = &shards[0];
    let methods = methods_of(&a.json["methods"], &a.name())?;
    let axes: Vec<(String, Vec<String>)> =
        a.json["axes"].as_array().map(|v| v.iter().map(|x| (x["key"].as_str().unwrap_or("").to_string(), Vec::new())).collect()).unwrap_or_default();
    // The values as the CSV carries them (TOML text), from the points' rows.
    let r = a.json["runs_per_point"].as_u64().unwrap_or(1) as usize;
    let total = a.part.total;
    let mut sweep = Sweep {
        scenario: a.json["scenario"].as_str().unwrap_or("").to_string(),
        digest: a.json["scenario_digest"].as_str().unwrap_or("").to_string(),
        base_seed: a.json["base_seed"].as_u64().unwrap_or(0),
        runs_per_point: r,
        methods,
        axes,
        points: Vec::new(),
        results: vec![None; total],
        shard: None,
    };
    let mut points: Vec<Option<Vec<String>>> = vec![None; total / r.max(1)];
    for s in &shards {
        let p = s.dir.join("sweep.csv");
        let text = std::fs::read_to_string(&p).or_else(|e| refuse(format!("{}: {e}", p.display())))?;
        let before: Vec<bool> = sweep.results.iter().map(Option::is_some).collect();
        sweep.read_csv(&text, &p.display().to_string()).map_err(MergeError::Refused)?;
        let new: Vec<usize> = (0..total).filter(|&i| sweep.results[i].is_some() && !before[i]).collect();
        let outside = new.iter().find(|&&i| i < s.part.first || i >= s.part.end);
        if new.len() != s.part.end - s.part.first || outside.is_some() {
            return refuse(format!(
                "{}: holds {} runs{}, its shard says runs {}..{}",
                p.display(),
                new.len(),
                outside.map(|i| format!(" (run {i} among them)")).unwrap_or_default(),
                s.part.first,
                s.part.end
            ));
        }
        let na = sweep.axes.len();
        for line in text.lines().skip(1) {
            let f: Vec<&str> = line.split(',').collect();
            if let Some(pt) = f.get(1).and_then(|x| x.parse::<usize>().ok()) {
                if let Some(slot) = points.get_mut(pt) {
                    slot.get_or_insert_with(|| f[4..4 + na].iter().map(|x| x.to_string()).collect());
                }
            }
        }
    }
    if let Some(i) = (0..total).find(|&i| sweep.results[i].is_none()) {
        return refuse(format!("run {i} is in no shard's sweep.csv"));
    }
    sweep.points = points.into_iter().map(Option::unwrap_or_default).collect();
    for (k, ax) in sweep.axes.iter_mut().enumerate() {
        let mut seen: Vec<String> = Vec::new();
        for p in &sweep.points {
            if let Some(v) = p.get(k) {
                if !seen.contains(v) {
                    seen.push(v.clone());
                }
            }
        }
        ax.1 = seen;
    }
    sweep.write(out).map_err(MergeError::Output)?;
    Ok(format!("merged {} shard(s) of sweep {} ({} runs × {} methods) into {}", shards.len(), sweep.scenario, total, sweep.methods.len(), out.display()))
}
