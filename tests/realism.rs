//! Issue 22: sensors, thruster dynamics and the Gauss–Markov current's
//! keys, each measured from the `trajectory.csv` a real `plant-sim` run
//! writes; the ideal run kept bit for bit; a realistic run the same through
//! lock-step `hil` over every transport (iceoryx2, UDP, Unix datagrams,
//! Zenoh) and with the firmware over serial (QEMU, against `sim --precision f32`);
//! the ensemble lanes.

use odin_ftc::{cut_to_ideal_columns, hil, plant_sim, plant_sim_bin, TempDir};
use std::collections::HashMap;
use std::path::Path;
use std::process::Command;

/// A `trajectory.csv`: columns by name.
struct Csv {
    cols: HashMap<String, Vec<f64>>,
    rows: usize,
}

impl Csv {
    fn read(path: &Path) -> Self {
        let text = std::fs::read_to_string(path).expect("trajectory.csv");
        let mut lines = text.lines();
        let names: Vec<String> = lines.next().expect("header").split(',').map(String::from).collect();
        let mut cols: HashMap<String, Vec<f64>> = names.iter().map(|n| (n.clone(), Vec::new())).collect();
        let mut rows = 0;
        for l in lines {
            for (n, v) in names.iter().zip(l.split(',')) {
                cols.get_mut(n).unwrap().push(v.parse().unwrap_or(f64::NAN));
            }
            rows += 1;
        }
        Self { cols, rows }
    }
    fn c(&self, n: &str) -> &[f64] {
        self.cols.get(n).unwrap_or_else(|| panic!("no column {n}"))
    }
}

/// `plant-sim sim` of scenario text; the run directory.
fn sim(d: &TempDir, tag: &str, text: &str, extra: &[&str]) -> std::path::PathBuf {
    let sc = d.write(format!("{tag}.toml"), text);
    let out = d.join(tag);
    let mut args = vec!["sim", "--scenario", sc.to_str().unwrap(), "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    let o = plant_sim(&args);
    assert!(o.status.success(), "{tag}: {}", String::from_utf8_lossy(&o.stderr));
    out
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

fn std(x: &[f64]) -> f64 {
    let m = mean(x);
    (x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (x.len() - 1) as f64).sqrt()
}

/// 100 s of Case 3 (10,000 control samples), every sensor key on some channel.
const SENSORS: &str = "name = \"sensors\"\nduration_s = 100.0\nseed = 5\n\
[current]\nkind = \"constant\"\nspeed_m_s = 0.2\n\
[sensors.position]\nnoise_std = 0.01\n\
[sensors.depth]\nnoise_std = 0.001\ndropout_rate = 0.2\n\
[sensors.attitude]\nbias = [0.01, -0.02, 0.03]\n\
[sensors.velocity]\nrate_hz = 20.0\nbias_walk_std = 0.01\n\
[sensors.angular_rate]\nlatency_s = 0.03\n";

#[test]
fn each_sensor_key_is_measured_from_the_csv() {
    let d = TempDir::new("realism-sensors");
    let csv = Csv::read(&sim(&d, "s", SENSORS, &[]).join("trajectory.csv"));
    assert_eq!(csv.rows, 10_000);
    let diff = |m: &str, t: &str| -> Vec<f64> { csv.c(m).iter().zip(csv.c(t)).map(|(a, b)| a - b).collect() };

    // noise_std: position x, y (z is the depth sensor's), 10,000 samples each.
    for i in 0..2 {
        let e = diff(&format!("meas_eta{i}"), &format!("eta{i}"));
        let s = std(&e);
        assert!((s / 0.01 - 1.0).abs() < 0.1, "position axis {i}: noise std {s}, want 0.01 within 10 %");
        assert!(mean(&e).abs() < 0.01 * 4.0 / 100.0, "position axis {i}: noise mean {}", mean(&e));
    }
    // depth overrides position's z: its noise is depth's, 1 mm.
    let ez = diff("meas_eta2", "eta2");
    // dropout_rate: a dropped sample holds the last one; a fresh one (with noise) never repeats it.
    let z = csv.c("meas_eta2");
    let held = (1..csv.rows).filter(|&k| z[k].to_bits() == z[k - 1].to_bits()).count() as f64 / (csv.rows - 1) as f64;
    assert!((held - 0.2).abs() < 0.02, "depth dropout fraction {held}, want 0.2");
    let fresh: Vec<f64> = (1..csv.rows).filter(|&k| z[k].to_bits() != z[k - 1].to_bits()).map(|k| ez[k]).collect();
    let s = std(&fresh);
    assert!((s / 0.001 - 1.0).abs() < 0.1, "depth noise std {s} (fresh samples), want 0.001");

    // bias: attitude, no noise, the mean (and every sample) is the bias.
    for (i, b) in [0.01, -0.02, 0.03].into_iter().enumerate() {
        let e = diff(&format!("meas_eta{}", i + 3), &format!("eta{}", i + 3));
        assert!((mean(&e) - b).abs() < 1e-12, "attitude axis {i}: bias mean {}, want {b}", mean(&e));
    }

    // rate_hz = 20 at a 100 Hz control rate: each velocity sample held 5 control periods,
    // taken at the first of them (no latency): the truth then plus the walking bias.
    for i in 0..3 {
        let (m, t) = (csv.c(&format!("meas_nu{i}")), csv.c(&format!("nu{i}")));
        let mut changes = Vec::new();
        for k in 1..csv.rows {
            if m[k].to_bits() != m[k - 1].to_bits() {
                changes.push(k);
            }
        }
        let gaps: Vec<usize> = changes.windows(2).map(|w| w[1] - w[0]).collect();
        assert!(gaps.iter().all(|g| *g == 5) && changes[0] == 5, "velocity axis {i}: held for {:?} samples, want 5", &gaps[..gaps.len().min(10)]);
        // bias_walk_std: the bias at sample j is the last one plus walk·√(0.05 s)·N(0,1).
        let b: Vec<f64> = (0..csv.rows).step_by(5).map(|k| m[k] - t[k]).collect();
        let inc: Vec<f64> = b.windows(2).map(|w| w[1] - w[0]).collect();
        let want = 0.01 * 0.05f64.sqrt();
        assert!((std(&inc) / want - 1.0).abs() < 0.1, "velocity axis {i}: walk increments std {}, want {want}", std(&inc));
    }

    // latency_s = 0.03 s = 30 plant steps = 3 control samples: the angular rate 3 samples late,
    // the initial one until the first arrives.
    for i in 3..6 {
        let (m, t) = (csv.c(&format!("meas_nu{i}")), csv.c(&format!("nu{i}")));
        for k in 0..csv.rows {
            let want = t[k.saturating_sub(3)];
            assert_eq!(m[k].to_bits(), want.to_bits(), "angular rate axis {}: sample {k} is not the truth of sample {}", i - 3, k.saturating_sub(3));
        }
    }
}

#[test]
fn same_seed_same_run_and_a_part_enabled_moves_no_other_parts_draws() {
    let d = TempDir::new("realism-seed");
    let a = std::fs::read(sim(&d, "a", SENSORS, &[]).join("trajectory.csv")).unwrap();
    let b = std::fs::read(sim(&d, "b", SENSORS, &[]).join("trajectory.csv")).unwrap();
    assert!(a == b, "the same seed gave two runs");
    let c = std::fs::read(sim(&d, "c", SENSORS, &["--seed", "6"]).join("trajectory.csv")).unwrap();
    assert!(a != c, "another seed gave the same run");
    // Position noise alone, then with every other part on: the position noise draws are the same
    // (the trajectories differ, so compare meas − truth to rounding).
    let alone = "name = \"p\"\nduration_s = 5.0\nseed = 9\n[sensors.position]\nnoise_std = 0.01\n";
    let with = format!(
        "{alone}[sensors.attitude]\nnoise_std = 0.001\nbias_walk_std = 0.01\ndropout_rate = 0.1\n[thrusters.dynamics]\ntime_constant_s = 0.05\n\
         [sensors.velocity]\nnoise_std = 0.01\n"
    );
    let p = Csv::read(&sim(&d, "alone", alone, &[]).join("trajectory.csv"));
    let q = Csv::read(&sim(&d, "with", &with, &[]).join("trajectory.csv"));
    assert!(p.c("eta0") != q.c("eta0"), "the other parts changed nothing");
    for i in 0..3 {
        for k in 0..p.rows {
            let (np, nq) = (p.c(&format!("meas_eta{i}"))[k] - p.c(&format!("eta{i}"))[k], q.c(&format!("meas_eta{i}"))[k] - q.c(&format!("eta{i}"))[k]);
            assert!((np - nq).abs() < 1e-12, "axis {i} sample {k}: position noise {np} alone, {nq} with the other parts");
        }
    }
}

#[test]
fn sections_present_but_zero_give_the_ideal_run_bit_for_bit() {
    let d = TempDir::new("realism-zero");
    let base = "name = \"z\"\nduration_s = 20.0\n[[fault]]\nthruster = 2\nkind = \"abrupt\"\nstart_s = 5.0\nseverity = 0.4\n";
    let zero = format!(
        "{base}[sensors.position]\nnoise_std = 0.0\nbias = 0.0\nbias_walk_std = 0.0\ndropout_rate = 0.0\nlatency_s = 0.0\n\
         [sensors.depth]\nnoise_std = 0.0\n[sensors.attitude]\nbias = [0.0, 0.0, 0.0]\n[sensors.velocity]\nrate_hz = 100.0\n[sensors.angular_rate]\n\
         [thrusters.dynamics]\ntime_constant_s = 0.0\ndeadband_n = 0.0\nreverse_gain = 1.0\n\
         [current]\nkind = \"gauss-markov\"\nmean_speed_m_s = 0.5\ntime_constant_s = 0.3333333333333333\ndirection_mean_deg = 0.0\n"
    );
    for m in ["fteso-ftc-pam", "li2019"] {
        let ideal = std::fs::read(sim(&d, &format!("ideal-{m}"), base, &["--method", m]).join("trajectory.csv")).unwrap();
        let real = sim(&d, &format!("zero-{m}"), &zero, &["--method", m]);
        let bytes = std::fs::read(real.join("trajectory.csv")).unwrap();
        assert!(cut_to_ideal_columns(&ideal) == cut_to_ideal_columns(&bytes), "{m}: the truth columns moved");
        assert!(ideal == bytes, "{m}: the measured or delivered columns differ from the ideal run's");
        let c = Csv::read(&real.join("trajectory.csv"));
        for i in 0..6 {
            assert_eq!(c.c(&format!("meas_eta{i}")), c.c(&format!("eta{i}")));
            assert_eq!(c.c(&format!("meas_nu{i}")), c.c(&format!("nu{i}")));
        }
    }
}

/// The force thruster 1 delivers for a command step of 100 N from rest,
/// plant step by plant step (the plant stepped by hand).
fn step_response(dynamics: &str) -> Vec<f64> {
    let sc = odin_ftc::short_scenario(1.0, &format!("[current]\nkind = \"none\"\n[thrusters.dynamics]\n{dynamics}"));
    let mut p = sim::build_plant(&sc);
    let mut u = [0.0; 8];
    u[0] = 100.0;
    (0..500).map(|_| p.step(&u)[0]).collect()
}

#[test]
fn a_thruster_step_response_is_the_first_order_lag_and_the_slew_limit() {
    let h: f64 = 0.001;
    let lag = step_response("time_constant_s = 0.1\n");
    for (n, f) in lag.iter().enumerate() {
        // Over plant step n the thruster has advanced n + 1 times toward 100 N.
        let want = 100.0 * (1.0 - (-(n as f64 + 1.0) * h / 0.1).exp());
        assert!((f - want).abs() < 1e-9, "lag step {n}: {f}, want {want}");
    }
    // After one time constant: 63.2 % of the step.
    assert!((lag[99] / 100.0 - (1.0 - (-1.0f64).exp())).abs() < 1e-9);
    let slew = step_response("slew_n_per_s = 500.0\n");
    for (n, f) in slew.iter().enumerate() {
        let want = (500.0 * h * (n as f64 + 1.0)).min(100.0);
        assert!((f - want).abs() < 1e-9, "slew step {n}: {f}, want {want}");
    }
    assert_eq!(slew[199], 100.0);
}

#[test]
fn deadband_reverse_gain_lag_and_the_fault_measured_from_the_csv() {
    let d = TempDir::new("realism-thrusters");
    let text = "name = \"t\"\nduration_s = 20.0\n[[fault]]\nthruster = 1\nkind = \"abrupt\"\nstart_s = 5.0\nseverity = 0.3\n\
                [thrusters.dynamics]\ndeadband_n = 20.0\nreverse_gain = 0.6\n";
    let c = Csv::read(&sim(&d, "db", text, &[]).join("trajectory.csv"));
    let (mut dead, mut rev, mut fwd) = (0, 0, 0);
    for i in 1..=8 {
        let (u, f) = (c.c(&format!("u{i}")), c.c(&format!("f{i}")));
        for k in 0..c.rows {
            let beta = if i == 1 && c.c("t")[k] >= 5.0 { 0.7 } else { 1.0 };
            let cmd = u[k].clamp(-200.0, 200.0);
            let want = if cmd.abs() < 20.0 {
                dead += 1;
                0.0
            } else if cmd < 0.0 {
                rev += 1;
                beta * 0.6 * cmd
            } else {
                fwd += 1;
                beta * cmd
            };
            assert!((f[k] - want).abs() <= 1e-12 * want.abs().max(1.0), "T{i} sample {k}: u {} delivered {}, want {want}", u[k], f[k]);
        }
    }
    assert!(dead > 100 && rev > 100 && fwd > 100, "the run did not exercise every branch: {dead} dead, {rev} reverse, {fwd} forward");

    // The lag in the closed loop: the delivered force follows the recurrence from the commands.
    let text = "name = \"l\"\nduration_s = 10.0\n[thrusters.dynamics]\ntime_constant_s = 0.05\n";
    let c = Csv::read(&sim(&d, "lag", text, &[]).join("trajectory.csv"));
    let g = 1.0 - (-0.001f64 / 0.05).exp();
    for i in 1..=8 {
        let (u, f) = (c.c(&format!("u{i}")), c.c(&format!("f{i}")));
        let mut a = 0.0;
        for k in 0..c.rows {
            let cmd = u[k].clamp(-200.0, 200.0);
            a += (cmd - a) * g; // the first plant step of period k
            assert!((f[k] - a).abs() < 1e-9, "T{i} sample {k}: delivered {}, lag gives {a}", f[k]);
            for _ in 1..10 {
                a += (cmd - a) * g;
            }
        }
    }
}

#[test]
fn bad_keys_are_rejected_with_file_line_key_and_reason() {
    let d = TempDir::new("realism-bad");
    let cases = [
        ("[sensors.position]\nnoise_std = -0.1\n", 6, "sensors.position.noise_std", "must be a finite number in [0, 100]"),
        ("[sensors.attitude]\nlatency_s = 0.0015\n", 6, "sensors.attitude.latency_s", "whole number of plant steps"),
        ("[sensors.velocity]\nrate_hz = 200.0\n", 6, "sensors.velocity.rate_hz", "must not exceed the control rate 100 Hz"),
        ("[sensors.velocity]\nrate_hz = 30.0\n", 6, "sensors.velocity.rate_hz", "whole number of plant steps"),
        ("[sensors.depth]\ndropout_rate = 1.0\n", 6, "sensors.depth.dropout_rate", "in [0, 1)"),
        ("[sensors.depth]\nbias = [0.1, 0.2]\n", 6, "sensors.depth.bias", "an array of 1"),
        ("[sensors.compass]\nnoise_std = 0.1\n", 5, "sensors.compass", "unknown field"),
        ("[thrusters.dynamics]\ntime_constant_s = -1.0\n", 6, "thrusters.dynamics.time_constant_s", "must be a finite number in [0, 10]"),
        ("[thrusters.dynamics]\ndeadband_n = 250.0\n", 6, "thrusters.dynamics.deadband_n", "below the thrust limit"),
        ("[thrusters.dynamics]\nreverse_gain = 1.5\n", 6, "thrusters.dynamics.reverse_gain", "[0, 1]"),
        ("[thrusters.dynamics]\nslew_n_per_s = 0.0\n", 6, "thrusters.dynamics.slew_n_per_s", "positive"),
        ("[current]\nspeed_std_m_s = -1.0\n", 6, "current.speed_std_m_s", "[0, 5]"),
        ("[current]\nkind = \"constant\"\ntime_constant_s = 1.0\n", 7, "current.time_constant_s", "does not apply to kind = \"constant\""),
    ];
    for (i, (extra, line, key, why)) in cases.into_iter().enumerate() {
        let p = d.write(format!("bad{i}.toml"), &format!("name = \"bad\"\nduration_s = 1.0\n\n\n{extra}"));
        let o = plant_sim(&["sim", "--scenario", p.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(6), "{extra}: {err}");
        let at = format!("{}:{line}:", p.display());
        assert!(err.contains(&at) && err.contains(&format!("`{key}`")) && err.contains(why), "{extra}: want {at} `{key}` {why}, got: {err}");
    }
}

/// A realistic run over lock-step `hil` is `plant-sim sim`'s, byte for byte.
fn lockstep_realistic(transport: &str) {
    let d = TempDir::new(&format!("realism-hil-{transport}"));
    let text = format!(
        "{}[thrusters.dynamics]\ntime_constant_s = 0.05\nslew_n_per_s = 2000.0\ndeadband_n = 2.0\nreverse_gain = 0.8\n",
        SENSORS.replace("duration_s = 100.0", "duration_s = 3.0")
    );
    let sc = d.write("real.toml", &text);
    let sim_dir = d.join("sim");
    let o = Command::new(plant_sim_bin()).args(["sim", "--scenario", sc.to_str().unwrap(), "--out", sim_dir.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let want = std::fs::read(sim_dir.join("trajectory.csv")).unwrap();
    let dir = d.join("hil");
    let o = hil(&["--transport", transport, "--scenario", sc.to_str().unwrap(), "--json", "--out", dir.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{transport}: {}", String::from_utf8_lossy(&o.stderr));
    let got = std::fs::read(dir.join("trajectory.csv")).unwrap();
    assert!(got == want, "{transport}: the realistic two-process CSV differs from `plant-sim sim`'s");
    // and the controller was fed the measurement, not the truth
    let c = Csv::read(&dir.join("trajectory.csv"));
    assert!(c.c("meas_eta0") != c.c("eta0"));
}

#[test]
fn a_realistic_lockstep_hil_run_is_sim_over_udp() {
    lockstep_realistic("udp");
}

#[test]
fn a_realistic_lockstep_hil_run_is_sim_over_iceoryx2() {
    lockstep_realistic("iceoryx2");
}

#[test]
fn a_realistic_lockstep_hil_run_is_sim_over_uds() {
    lockstep_realistic("uds");
}

/// The firmware in the loop over serial (QEMU) receives the same measured
/// frames: a realistic run gives the bits of `sim --precision f32` in every
/// column both logs have.
#[test]
fn a_realistic_run_with_the_firmware_over_serial_is_sim_f32() {
    let ok = Command::new("qemu-system-arm").arg("--version").output().map(|o| o.status.success()).unwrap_or(false);
    assert!(ok, "qemu-system-arm is needed: apt-get install -y --no-install-recommends qemu-system-arm");
    let d = TempDir::new("realism-qemu");
    let text = format!("{}[thrusters.dynamics]\ntime_constant_s = 0.05\nreverse_gain = 0.8\n", SENSORS.replace("duration_s = 100.0", "duration_s = 3.0"));
    let sc = d.write("real.toml", &text);
    let sim_dir = d.join("sim32");
    let o = plant_sim(&["sim", "--scenario", sc.to_str().unwrap(), "--precision", "f32", "--out", sim_dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let dir = d.join("qemu");
    let o = plant_sim(&[
        "hil",
        "--transport",
        "serial",
        "--controller",
        "qemu",
        "--json",
        "--peer-timeout-ms",
        "20000",
        "--connect-timeout-s",
        "600",
        "--scenario",
        sc.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (a, b) = (Csv::read(&sim_dir.join("trajectory.csv")), Csv::read(&dir.join("trajectory.csv")));
    assert_eq!(a.rows, b.rows);
    let mut compared = 0;
    for (name, col) in &a.cols {
        if let Some(other) = b.cols.get(name) {
            if name.starts_with("round_trip") || name.starts_with("release_lateness") {
                continue;
            }
            let same = col.iter().zip(other).all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()));
            assert!(same, "column {name} differs between sim --precision f32 and the firmware");
            compared += 1;
        }
    }
    assert!(compared >= 64, "{compared} columns compared (all but the two real-time timing columns)");
    assert!(a.c("meas_eta0") != a.c("eta0"), "the firmware was fed the measurement");
}

/// The ensemble lanes support the new parts: `montecarlo` (plants several per
/// SIMD register, one recorded current per seed) gives each realistic run
/// the metrics of that run alone.
#[test]
fn the_ensemble_lanes_give_each_realistic_run_its_own_metrics() {
    use controller::Method;
    use sim::{Collect, InProcess, MissPolicy};
    let base = odin_ftc::short_scenario(
        4.0,
        "seed = 40\n[current]\nkind = \"gauss-markov\"\nspeed_std_m_s = 0.1\n[[fault]]\nthruster = 1\nkind = \"abrupt\"\nstart_s = 1.0\nseverity = 0.3\n\
         [sensors.position]\nnoise_std = 0.01\nrate_hz = 20.0\nlatency_s = 0.02\n[sensors.angular_rate]\nnoise_std = 0.002\ndropout_rate = 0.1\n\
         [thrusters.dynamics]\ntime_constant_s = 0.05\nslew_n_per_s = 2000.0\ndeadband_n = 2.0\nreverse_gain = 0.8\n",
    );
    let ens = plant_sim::montecarlo::run(&base, 5, &Method::ALL, 2, false).expect("ensemble");
    for (i, row) in ens.runs.iter().enumerate() {
        for (j, m) in ens.methods.iter().enumerate() {
            let mut sc = base.clone().with_method(*m);
            sc.seed = base.seed + i as u64;
            let mut link = InProcess::<f64>::new(&sc).expect("controller");
            let alone = sim::run(&sc, &mut link, &mut Collect::default(), MissPolicy::default(), &sim::no_clock).expect("run");
            assert_eq!(format!("{:?}", row[j]), format!("{:?}", alone.metrics), "seed {} {}", sc.seed, m.id());
        }
    }
    assert_ne!(format!("{:?}", ens.runs[0][0]), format!("{:?}", ens.runs[1][0]));
}

#[test]
fn a_realistic_lockstep_hil_run_is_sim_over_zenoh() {
    lockstep_realistic("zenoh");
}
