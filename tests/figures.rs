//! Figures: produced, non-empty, and never hanging (issue 8 item 6, issue 11).

use sim::Sample;
use std::path::Path;
use std::sync::mpsc;
use std::time::Duration;

fn sample(k: u64, d: f64) -> Sample {
    Sample {
        k,
        t: k as f64 * 0.01,
        eta: [d, 0.0, 0.0, 0.0, 0.0, 0.0],
        nu: [0.0; 6],
        eta_d: [0.0; 6],
        u: [0.0; 8],
        z2hat: [0.0; 6],
        status: 0,
        missed: false,
        link: Default::default(),
        timing: Default::default(),
        z2true: [0.0; 6],
        vc: [0.0; 3],
        meas_eta: [d, 0.0, 0.0, 0.0, 0.0, 0.0],
        meas_nu: [0.0; 6],
        f: [0.0; 8],
    }
}

/// Draws `trajectory.png` on another thread; fails if it does not finish in time.
fn draw_within(samples: Vec<Sample>, path: &Path) -> Result<(), String> {
    let (tx, rx) = mpsc::channel();
    let p = path.to_path_buf();
    std::thread::spawn(move || {
        let r = plant_sim::plot::trajectory_png(&p, "test", &samples).map_err(|e| e.to_string());
        let _ = tx.send(r);
    });
    match rx.recv_timeout(Duration::from_secs(30)) {
        Ok(r) => r,
        Err(_) => Err("plotting did not finish within 30 s (an endless loop on a non-finite axis bound)".into()),
    }
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("odin-figures-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn zero_samples_give_a_note_not_a_hang() {
    let d = tmp("zero");
    let p = d.join("trajectory.png");
    draw_within(Vec::new(), &p).unwrap();
    assert!(std::fs::metadata(&p).unwrap().len() > 1000);
}

#[test]
fn non_finite_distance_error_gives_a_note_not_a_hang() {
    let d = tmp("nan");
    let p = d.join("trajectory.png");
    let mut s: Vec<Sample> = (0..50).map(|k| sample(k, 0.1 + k as f64 * 1e-3)).collect();
    s.push(sample(50, f64::NAN));
    s.push(sample(51, f64::INFINITY));
    draw_within(s, &p).unwrap();
    let all_nan: Vec<Sample> = (0..5).map(|k| sample(k, f64::NAN)).collect();
    draw_within(all_nan, &d.join("b.png")).unwrap();
    let all_inf: Vec<Sample> = (0..5).map(|k| sample(k, f64::INFINITY)).collect();
    draw_within(all_inf, &d.join("c.png")).unwrap();
    let zero: Vec<Sample> = (0..5).map(|k| sample(k, 0.0)).collect();
    draw_within(zero, &d.join("d.png")).unwrap();
}

fn png_ok(p: &Path) {
    let b = std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    assert!(b.len() > 5000 && b.starts_with(b"\x89PNG\r\n\x1a\n"), "{} is not a non-empty PNG ({} bytes)", p.display(), b.len());
}

fn svg_ok(p: &Path) {
    let s = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    assert!(s.contains("<svg") && s.contains("</svg>") && s.contains("<polyline") || s.contains("<path"), "{} is not a drawn SVG", p.display());
}

/// `sim --out` writes every figure (PNG and SVG) after `metrics.json`, the
/// CSV carries the truth columns, and `plot DIR` / `plot DIR DIR` redraw them.
#[test]
fn sim_out_and_plot_write_every_figure() {
    let dir = odin_ftc::TempDir::new("figures");
    let sc = dir.path().join("short.toml");
    std::fs::write(&sc, odin_ftc::short_text(3.0, "seed = 4\n[[fault]]\nthruster = 2\nkind = \"abrupt\"\nstart_s = 1.0\nseverity = 0.3\n")).unwrap();
    let bin = odin_ftc::plant_sim_bin();
    let mut runs = Vec::new();
    for m in ["fteso-ftc-pam", "li2019"] {
        let out = dir.path().join(m);
        let o =
            std::process::Command::new(&bin).args(["sim", "--scenario", sc.to_str().unwrap(), "--method", m, "--out", out.to_str().unwrap()]).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
        let header = csv.lines().next().unwrap();
        assert!(
            header.contains(",status,")
                && header.contains("z2true0,z2true1,z2true2,z2true3,z2true4,z2true5,vc0,vc1,vc2,meas_eta0,")
                && header.ends_with(",f7,f8"),
            "{header}"
        );
        for f in ["trajectory", "path", "errors", "thrusters", "disturbance", "current"] {
            png_ok(&out.join(format!("{f}.png")));
            svg_ok(&out.join(format!("{f}.svg")));
            std::fs::remove_file(out.join(format!("{f}.png"))).unwrap();
        }
        assert!(!out.join("timing.png").exists(), "no timing figure for a run without timing columns");
        let o = std::process::Command::new(&bin).args(["plot", out.to_str().unwrap()]).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        png_ok(&out.join("disturbance.png"));
        runs.push(out);
    }
    let ov = dir.path().join("overlay");
    let o =
        std::process::Command::new(&bin).args(["plot", runs[0].to_str().unwrap(), runs[1].to_str().unwrap(), "--out", ov.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["trajectory", "errors", "thrusters", "disturbance"] {
        png_ok(&ov.join(format!("{f}.png")));
    }
    // Several directories without --out is a usage error, not a guess.
    let o = std::process::Command::new(&bin).args(["plot", runs[0].to_str().unwrap(), runs[1].to_str().unwrap()]).output().unwrap();
    assert!(!o.status.success());
}

/// A real-time log (the seam's `link`, `release_lateness_us`, `round_trip_us`
/// columns) gets the timing figure with its failsafe interval.
#[test]
fn timing_figure_from_a_real_time_log() {
    let dir = odin_ftc::TempDir::new("figures-timing");
    let mut csv = String::from("t,eta0,eta_d0,u1,status,link,release_lateness_us,round_trip_us\n");
    for k in 0..200 {
        let link = if (80..120).contains(&k) { "failsafe" } else { "fresh" };
        csv.push_str(&format!("{},{},0,1,0,{link},{},{}\n", k as f64 * 0.01, 0.1, 5.0 + (k % 7) as f64, 40.0 + (k % 5) as f64));
    }
    let table = plant_sim::plot::Table::parse(&csv, "t.csv").unwrap();
    assert!(plant_sim::plot::has_timing(&table));
    let run = plant_sim::plot::Run { table, ctx: Default::default() };
    let files = plant_sim::plot::write_figures(dir.path(), "rt", &[run]).unwrap();
    assert!(files.iter().any(|f| f.ends_with("timing.png")));
    png_ok(&dir.path().join("timing.png"));
    // A bad cell names the file, line and column.
    let e = plant_sim::plot::Table::parse("t,eta0\n0,1\n0.01,x\n", "bad.csv").unwrap_err();
    assert!(e.contains("bad.csv:3") && e.contains("eta0"), "{e}");
}

/// Monte Carlo: the same base seed gives the same result for any `--jobs`,
/// runs differ by seed, and the claims table counts every run.
#[test]
fn montecarlo_is_independent_of_jobs() {
    let sc = odin_ftc::short_scenario(2.0, "seed = 11");
    let methods = controller::Method::ALL;
    let a = plant_sim::montecarlo::run(&sc, 4, &methods, 1, false).unwrap();
    let b = plant_sim::montecarlo::run(&sc, 4, &methods, 3, false).unwrap();
    // Debug text compares NaN (no after-20 s window in a 2 s run) as equal, bit for bit otherwise.
    assert_eq!(format!("{:?}", a.runs), format!("{:?}", b.runs), "per-run metrics depend on --jobs");
    let (mut ja, mut jb) = (a.json(), b.json());
    ja.as_object_mut().unwrap().remove("provenance");
    jb.as_object_mut().unwrap().remove("provenance");
    assert_eq!(ja, jb);
    assert_ne!(a.runs[0][0].sscs_n2, a.runs[1][0].sscs_n2, "seeds must differ");
    // Each run equals a single run of that seed.
    let mut one = sc.clone().with_method(methods[1]);
    one.seed = 11 + 2;
    let r = odin_ftc::run::<f64>(&one);
    assert_eq!(format!("{:?}", r.result.metrics), format!("{:?}", a.runs[2][1]));
    for (_, h) in a.claims() {
        assert_eq!(h.unwrap().1, 4);
    }
    let st = a.stats(methods[0], "sscs_1e7_n2").unwrap();
    assert!(st.ci95.0 <= st.mean && st.mean <= st.ci95.1 && st.std > 0.0);
}

/// `hil --out` draws what `sim --out` draws, and for a real-time run the
/// timing figure too. It used to draw `trajectory.png` alone, so the
/// lateness and round trip of a real-time run were in no figure unless
/// `plot DIR` was run after it.
#[test]
fn hil_realtime_out_writes_every_figure_with_the_timing() {
    let dir = odin_ftc::TempDir::new("figures-hil");
    let out = dir.join("rt");
    let o = std::process::Command::new(odin_ftc::plant_sim_bin())
        .args(["hil", "--scenario", "case2", "--mode", "realtime", "--duration-s", "2", "--out"])
        .arg(&out)
        .arg("--controller-bin")
        .arg(odin_ftc::controller_bin())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("warning"), "{err}");
    for kind in ["trajectory", "path", "errors", "thrusters", "disturbance", "current", "timing"] {
        png_ok(&out.join(format!("{kind}.png")));
        svg_ok(&out.join(format!("{kind}.svg")));
    }
    assert!(String::from_utf8_lossy(&o.stdout).contains("figures (PNG + SVG)"));
}
