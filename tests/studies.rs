//! Issue 23: studies — the pd baseline, `--set` on montecarlo/table1/report,
//! `sweep`, shards and `merge`, claims as the paper states them, SSCS per
//! phase. Real processes (this build's `plant-sim`) and real files.

use odin_ftc::{json_of, plant_sim};
use serde_json::Value;
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("odin-studies-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn without_provenance(p: &Path) -> Value {
    let mut v: Value = serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("provenance");
    v
}

#[test]
fn pd_runs_as_a_method_and_is_worse_at_tracking_than_the_observer_methods() {
    // Before issue 23: `--method pd` was refused (unknown method, exit 6).
    let pd = plant_sim(&["sim", "--scenario", "case1", "--method", "pd", "--duration-s", "30", "--json"]);
    assert!(pd.status.success(), "{}", stderr(&pd));
    let pd = json_of(&pd);
    assert_eq!(pd["method"], "pd");
    let ftc = json_of(&plant_sim(&["sim", "--scenario", "case1", "--method", "fteso-ftc-pam", "--duration-s", "30", "--json"]));
    // What the observer buys: the offset PD leaves under the current.
    let (a, b) = (pd["mean_distance_error_after_20s_m"].as_f64().unwrap(), ftc["mean_distance_error_after_20s_m"].as_f64().unwrap());
    assert!(a > 10.0 * b, "pd {a} vs fteso-ftc-pam {b}");
    // montecarlo --method pd: one column; Table 1's paper column is "—" for it (report.rs unit test).
    let mc = plant_sim(&["montecarlo", "--scenario", "case1", "--runs", "2", "--method", "pd", "--json"]);
    assert!(mc.status.success(), "{}", stderr(&mc));
    let mc = json_of(&mc);
    assert_eq!(mc["methods"].as_object().unwrap().keys().collect::<Vec<_>>(), ["pd"]);
}

#[test]
fn set_reaches_montecarlo_table1_and_report_through_sims_override_path() {
    // Before issue 23 these commands had no --set (clap: exit 2, "unexpected argument").
    let base = json_of(&plant_sim(&["montecarlo", "--scenario", "case1", "--runs", "1", "--method", "fteso-ftc", "--json"]));
    let set = plant_sim(&["montecarlo", "--scenario", "case1", "--runs", "1", "--method", "fteso-ftc", "--set", "gains.k1_b_scale=1.0", "--json"]);
    assert!(set.status.success(), "{}", stderr(&set));
    let set = json_of(&set);
    let m = |v: &Value| v["methods"]["fteso-ftc"]["mean_distance_error_m"]["mean"].as_f64().unwrap();
    // The measured effect of the issue: k1_b_scale = 1 more than halves fteso-ftc's mean δ.
    assert!(m(&set) < 0.6 * m(&base), "{} vs {}", m(&set), m(&base));
    // The same key refused the way `sim --set` refuses it: exit 6, naming key and origin.
    for cmd in [&["montecarlo", "--scenario", "case1", "--runs", "1"][..], &["table1"][..], &["report", "--runs", "2"][..]] {
        let mut args = cmd.to_vec();
        args.extend(["--set", "gains.k1_b_scale=-1"]);
        let o = plant_sim(&args);
        assert_eq!(o.status.code(), Some(6), "{args:?}: {}", stderr(&o));
        let e = stderr(&o);
        assert!(e.contains("gains.k1_b_scale") && e.contains("--set gains.k1_b_scale=-1"), "{args:?}: {e}");
    }
}

#[test]
fn sweep_rejects_bad_axes_and_shards_before_any_run() {
    let base = ["sweep", "--scenario", "case1", "--runs", "1"];
    for (axis, code, want) in [
        ("gains.nope=1,2", 6, "gains.nope"),
        ("gains.k1_b_scale=2:0.25:4", 2, "reversed"),
        ("gains.k1_b_scale=1:1:4", 2, "empty"),
        ("gains.k1_b_scale=0.25:2:1", 2, "at least 2"),
        ("fault[0].severity=0:2:3", 6, "fault[0].severity"),
    ] {
        let mut a = base.to_vec();
        a.extend(["--axis", axis]);
        let t0 = std::time::Instant::now();
        let o = plant_sim(&a);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(code), "{axis}: {e}");
        assert!(e.contains(want) && e.contains(axis.split('=').next().unwrap()), "{axis}: {e}");
        assert!(!e.contains("runs in"), "{axis}: ran before refusing: {e}");
        let _ = t0;
    }
    for shard in ["3/2", "0/0", "1/9"] {
        let o = plant_sim(&["sweep", "--scenario", "case1", "--axis", "fault[0].severity=0,1", "--shard", shard]);
        assert_eq!(o.status.code(), Some(2), "{shard}: {}", stderr(&o));
        assert!(stderr(&o).contains(&format!("--shard {shard}")), "{}", stderr(&o));
    }
}

/// A small two-axis sweep, 10 s per run (every method, one seed per point).
const SWEEP: [&str; 14] = [
    "sweep",
    "--scenario",
    "case1",
    "--set",
    "duration_s=10",
    "--axis",
    "fault[0].severity=0,1",
    "--axis",
    "fault[0].thruster=1,2,3",
    "--method",
    "all",
    "--runs",
    "1",
    "--json",
];

fn sweep(extra: &[&str], out: &Path) {
    let mut a = SWEEP.to_vec();
    a.extend(extra);
    a.extend(["--out", out.to_str().unwrap()]);
    let o = plant_sim(&a);
    assert!(o.status.success(), "{a:?}: {}", stderr(&o));
}

#[test]
fn a_sharded_sweep_merges_into_the_files_of_the_unsharded_run() {
    let (whole, s1, s2, s3, merged) = (tmp("whole"), tmp("s1"), tmp("s2"), tmp("s3"), tmp("merged"));
    sweep(&[], &whole);
    sweep(&["--shard", "1/3"], &s1);
    sweep(&["--shard", "2/3"], &s2);
    sweep(&["--shard", "3/3"], &s3);
    let o = plant_sim(&["merge", s3.to_str().unwrap(), s1.to_str().unwrap(), s2.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut n = 0;
    for e in std::fs::read_dir(&whole).unwrap() {
        let name = e.unwrap().file_name();
        let (a, b) = (whole.join(&name), merged.join(&name));
        if name == "sweep.json" {
            assert_eq!(without_provenance(&a), without_provenance(&b), "sweep.json");
        } else {
            assert!(std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(), "{name:?} differs");
        }
        n += 1;
    }
    assert!(n >= 13, "{n} files");
    // 6 points × 4 methods, one row per run; a run lost with thruster 1 is a result, not an abort.
    let csv = std::fs::read_to_string(whole.join("sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 6 * 4);
    let js = without_provenance(&whole.join("sweep.json"));
    assert_eq!(js["points"].as_array().unwrap().len(), 6);
    assert!(js["points"][0]["methods"]["pd"]["mean_distance_error_m"]["mean"].is_number());

    // Refusals, exit 15, naming what is wrong: a missing shard, an overlap, another study.
    let refused = |dirs: &[&Path], want: &str| {
        let mut a: Vec<&str> = vec!["merge"];
        a.extend(dirs.iter().map(|d| d.to_str().unwrap()));
        let out = tmp("refused");
        a.extend(["--out", out.to_str().unwrap()]);
        let o = plant_sim(&a);
        assert_eq!(o.status.code(), Some(15), "{a:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(want), "{a:?}: {}", stderr(&o));
        assert!(!out.exists(), "a refused merge wrote {}", out.display());
    };
    refused(&[&s1, &s3], "runs 2..4 are missing");
    refused(&[&s1, &s2, &s2, &s3], "overlaps");
    let other = tmp("other");
    let mut a = SWEEP.to_vec();
    a[4] = "duration_s=5";
    a.extend(["--shard", "2/3", "--out", other.to_str().unwrap()]);
    assert!(plant_sim(&a).status.success());
    refused(&[&s1, &other, &s3], "different studies");
    for d in [whole, s1, s2, s3, merged, other] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_sharded_montecarlo_merges_into_the_files_of_the_unsharded_run() {
    let (whole, a, b, merged) = (tmp("mc-whole"), tmp("mc-a"), tmp("mc-b"), tmp("mc-merged"));
    let run = |extra: &[&str], out: &Path| {
        let mut args = vec!["montecarlo", "--scenario", "case1", "--set", "duration_s=10", "--runs", "9", "--json", "--out", out.to_str().unwrap()];
        args.extend(extra);
        let o = plant_sim(&args);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    };
    run(&[], &whole);
    run(&["--shard", "1/2"], &a);
    run(&["--shard", "2/2"], &b);
    let o = plant_sim(&["merge", a.to_str().unwrap(), b.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["montecarlo.md", "montecarlo.png", "montecarlo.svg"] {
        assert!(std::fs::read(whole.join(f)).unwrap() == std::fs::read(merged.join(f)).unwrap(), "{f} differs");
    }
    assert_eq!(without_provenance(&whole.join("montecarlo.json")), without_provenance(&merged.join("montecarlo.json")));
    // Shards are lane-aligned: 9 runs are 3 groups of 4; shard 1/2 holds group 0 (runs 0..4).
    let sa = without_provenance(&a.join("montecarlo.json"));
    assert_eq!((sa["shard"]["first_run"].as_u64(), sa["shard"]["end_run"].as_u64()), (Some(0), Some(4)));
    // The environment gives the shard with --shard auto (a Slurm array task).
    let auto = tmp("mc-auto");
    let o = std::process::Command::new(odin_ftc::plant_sim_bin())
        .args(["montecarlo", "--scenario", "case1", "--set", "duration_s=10", "--runs", "9", "--json", "--shard", "auto", "--out", auto.to_str().unwrap()])
        .env("SLURM_ARRAY_TASK_ID", "1")
        .env("SLURM_ARRAY_TASK_COUNT", "2")
        .env("SLURM_ARRAY_TASK_MIN", "0")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let mut x = without_provenance(&auto.join("montecarlo.json"));
    let mut y = without_provenance(&b.join("montecarlo.json"));
    x.as_object_mut().unwrap().remove("scenario_digest");
    y.as_object_mut().unwrap().remove("scenario_digest");
    assert_eq!(x, y, "--shard auto with task 1 of 2 is --shard 2/2");
    for d in [whole, a, b, merged, auto] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn claims_test_pam_below_li2019_literally_and_sscs_has_phases() {
    let o = plant_sim(&["montecarlo", "--scenario", "case1", "--runs", "4", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let js = json_of(&o);
    let claims = js["claims"].as_array().unwrap();
    let find =
        |prefix: &str| claims.iter().find(|c| c["claim"].as_str().unwrap().starts_with(prefix)).unwrap_or_else(|| panic!("no claim {prefix}: {claims:?}"));
    // Measured in the issue: taken literally, PAM's mean δ is below li2019's in 0 of 30 Case 1 seeds.
    let below = find("fteso-ftc-pam mean δ below li2019's");
    assert_eq!((below["kind"].as_str(), below["holds"].as_u64(), below["runs"].as_u64()), (Some("claim"), Some(0), Some(4)));
    let within = find("observation: fteso-ftc-pam mean δ within 5 %");
    assert_eq!((within["kind"].as_str(), within["holds"].as_u64()), (Some("observation"), Some(4)));
    // SSCS per phase: the whole gap between PAM and FTC is the high-gain phase; after the ramp they agree.
    let m = |id: &str, k: &str| js["methods"][id][k]["mean"].as_f64().unwrap();
    assert!(m("fteso-ftc-pam", "sscs_before_ramp_1e7_n2") > 5.0 * m("fteso-ftc", "sscs_before_ramp_1e7_n2"));
    let after = (m("fteso-ftc-pam", "sscs_after_ramp_1e7_n2"), m("fteso-ftc", "sscs_after_ramp_1e7_n2"));
    assert!((after.0 - after.1).abs() < 0.02 * after.1, "{after:?}");
    let sum: f64 = ["sscs_before_ramp_1e7_n2", "sscs_ramp_1e7_n2", "sscs_after_ramp_1e7_n2"].iter().map(|k| m("li2019", k)).sum();
    assert!((sum - m("li2019", "sscs_1e7_n2")).abs() < 1e-9 * sum);
}
