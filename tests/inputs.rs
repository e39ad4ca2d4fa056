//! Issue 12: scenario inputs that cannot hurt. One test (or one table row)
//! per rule of `docs/scenario.md`: bounds, cross-key rules, file kinds and
//! sizes, errors that point at the line, overrides, divergence, empty
//! metric windows. Every row of `BOUNDS` was accepted by the code before
//! the issue (checked with `fuzz/check_before.sh`-style runs of the old binary).

use odin_ftc::{parse, parse_ok, plant_sim, TempDir};
use serde_json::Value;
use sim::scenario::{Overrides, Scenario, ScenarioError, MAX_FILE_BYTES, ODIN_TOML};
use std::process::Command;

/// (what, scenario text, the key the rejection must name).
pub const BOUNDS: &[(&str, &str, &str)] = &[
    ("duration 1e9 s (800 GB pre-allocated before)", "duration_s = 1e9\n", "duration_s"),
    ("duration 1e20 s (capacity overflow before)", "duration_s = 1e20\n", "duration_s"),
    ("duration above 3600 s", "duration_s = 3600.01\n", "duration_s"),
    ("control period 1e9 s (blamed on duration_s before)", "control_period_s = 1e9\n", "control_period_s"),
    ("control period above 1 s", "duration_s = 10\ncontrol_period_s = 2.0\nplant_step_s = 0.5\n", "control_period_s"),
    ("plant step 1e-300 s (u64::MAX substeps before)", "plant_step_s = 1e-300\n", "plant_step_s"),
    ("more than 1000 substeps", "duration_s = 10\ncontrol_period_s = 0.1\nplant_step_s = 0.00001\n", "plant_step_s"),
    ("more than 360000 samples", "duration_s = 3600\ncontrol_period_s = 0.0001\nplant_step_s = 0.0001\n", "duration_s"),
    ("more than 1e7 plant steps", "duration_s = 3600\ncontrol_period_s = 0.01\nplant_step_s = 0.00001\n", "duration_s"),
    ("model scale 1e-300", "model_scale = 1e-300\n", "model_scale"),
    ("model scale 1e300", "model_scale = 1e300\n", "model_scale"),
    ("model scale 11", "model_scale = 11.0\n", "model_scale"),
    ("current speed with gauss-markov", "[current]\nkind = \"gauss-markov\"\nspeed_m_s = 0.3\n", "current.speed_m_s"),
    ("NaN current angle with gauss-markov", "[current]\nbeta_deg = nan\n", "current.beta_deg"),
    ("current angle with none", "[current]\nkind = \"none\"\nalpha_deg = 1.0\n", "current.alpha_deg"),
    ("constant current of 50 m/s", "[current]\nkind = \"constant\"\nspeed_m_s = 50.0\n", "current.speed_m_s"),
    ("constant current angle 1e9°", "[current]\nkind = \"constant\"\nbeta_deg = 1e9\n", "current.beta_deg"),
    ("force_n on an abrupt fault", "[[fault]]\nthruster = 1\nkind = \"abrupt\"\nforce_n = 10.0\n", "fault[0].force_n"),
    ("ramp_s on an abrupt fault", "[[fault]]\nthruster = 1\nramp_s = 5.0\n", "fault[0].ramp_s"),
    ("severity on a stuck fault", "[[fault]]\nthruster = 1\nkind = \"stuck\"\nseverity = 0.5\n", "fault[0].severity"),
    ("force_n on an incipient fault", "[[fault]]\nthruster = 1\nkind = \"incipient\"\nforce_n = 1.0\n", "fault[0].force_n"),
    ("an empty fault table", "[[fault]]\n", "fault[0]"),
    ("an empty second fault table", "[[fault]]\nthruster = 2\n[[fault]]\n", "fault[1]"),
    ("fault start 1e9 s", "[[fault]]\nthruster = 1\nstart_s = 1e9\n", "fault[0].start_s"),
    ("incipient ramp 1e9 s", "[[fault]]\nthruster = 1\nkind = \"incipient\"\nramp_s = 1e9\n", "fault[0].ramp_s"),
    ("radius_m on a hold reference", "[reference]\nkind = \"hold\"\nradius_m = 3.0\n", "reference.radius_m"),
    ("NaN vz on a hold reference", "[reference]\nkind = \"hold\"\nvz_m_s = nan\n", "reference.vz_m_s"),
    ("hold pose at 90° pitch", "[reference]\nkind = \"hold\"\neta = [0.0, 0.0, 0.0, 0.0, 1.5707963267948966, 0.0]\n", "reference.eta"),
    ("hold pose 1e6 m away", "[reference]\nkind = \"hold\"\neta = [1e6, 0.0, 0.0, 0.0, 0.0, 0.0]\n", "reference.eta[0]"),
    ("spiral radius 1e6 m", "[reference]\nradius_m = 1e6\n", "reference.radius_m"),
    ("spiral rate 1e3 rad/s", "[reference]\nomega_rad_s = 1e3\n", "reference.omega_rad_s"),
    ("initial position 1e6 m", "[initial]\neta = [1e6, 0.0, 0.0, 0.0, 0.0, 0.0]\n", "initial.eta[0]"),
    ("initial roll 100 rad", "[initial]\neta = [0.0, 0.0, 0.0, 100.0, 0.0, 0.0]\n", "initial.eta[3]"),
    ("initial rate 1e3", "[initial]\neta_dot = [1e3, 0.2, 0.2, 0.2, 0.2, 0.2]\n", "initial.eta_dot[0]"),
    ("a name with an ANSI escape", "name = \"\\u001b[31mred\"\n", "name"),
    ("a 200-character name", "name = \"aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa\"\n", "name"),
    ("an empty name", "name = \"\"\n", "name"),
    ("gain K = 1e300", "[gains]\nK = 1e300\n", "gains.K"),
    ("PAM horizon t3 = 1e300", "[gains]\nt3 = 1e300\n", "gains.t3"),
    ("k1_a element 1e300", "[gains]\nk1_a = [125.0, 125.0, 125.0, 25.0, 25.0, 1e300]\n", "gains.k1_a"),
];

#[test]
fn every_bound_and_cross_key_rule_is_enforced_naming_the_key() {
    let mut failures = Vec::new();
    for (what, text, key) in BOUNDS {
        match parse(text) {
            Ok(_) => failures.push(format!("{what}: accepted")),
            Err(e) if e.key != *key => failures.push(format!("{what}: key `{}` (expected `{key}`): {e}", e.key)),
            Err(e) => {
                if e.line.is_none() {
                    failures.push(format!("{what}: no line: {e}"));
                }
                if e.to_string().contains('\u{1b}') {
                    failures.push(format!("{what}: raw escape in {e:?}"));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{} of {} rules wrong:\n{}", failures.len(), BOUNDS.len(), failures.join("\n"));
}

#[test]
fn boundaries_inside_the_ranges_are_accepted() {
    // The largest run allowed: 3600 s at 10 ms, 1 ms plant step (3.6e6 plant steps).
    let sc = parse_ok("duration_s = 3600\n");
    assert_eq!((sc.samples(), sc.substeps()), (360_000, 10));
    parse_ok("duration_s = 10\ncontrol_period_s = 1.0\nplant_step_s = 0.001\n");
    parse_ok("duration_s = 1\ncontrol_period_s = 0.01\nplant_step_s = 0.00001\n");
    parse_ok("model_scale = 0.1\n");
    parse_ok("model_scale = 10\n");
    parse_ok("[current]\nkind = \"constant\"\nspeed_m_s = 5.0\nbeta_deg = -360\nalpha_deg = 90\n");
    parse_ok(&"[[fault]]\nthruster = 1\n".repeat(64));
    assert_eq!(parse(&"[[fault]]\nthruster = 1\n".repeat(65)).unwrap_err().key, "fault");
    // A fault that only names its thruster is a 30 % abrupt loss at 20 s (the documented defaults).
    let f = parse_ok("[[fault]]\nthruster = 4\n").faults;
    assert_eq!(f, vec![sim::fault::Fault { thruster: 3, start_s: 20.0, kind: sim::fault::FaultKind::Abrupt { severity: 0.3 } }]);
    // A file without `name` is named after the file, not after Case 3.
    let sc = Scenario::from_str("duration_s = 10.0\n", "dir/my-run.toml", None).unwrap();
    assert_eq!(sc.name, "my-run");
}

#[test]
fn syntax_errors_give_line_and_column() {
    let e = parse("duration_s = 10.0\nx = = 3\n").unwrap_err();
    assert_eq!(e.line, Some((2, 5)), "{e}");
    assert!(e.message.starts_with("TOML syntax") && e.message.len() > "TOML syntax: ".len(), "{e}");
    assert!(e.to_string().starts_with("test.toml:2:5: TOML syntax"), "{e}");
    let e = parse("[gains\n").unwrap_err();
    assert_eq!(e.line.map(|l| l.0), Some(1), "{e}");
    // A NUL byte: named, with its place (the message was empty before).
    let e = parse("duration_s = 10.0\nseed = 1\0\n").unwrap_err();
    assert_eq!(e.line, Some((2, 9)), "{e}");
    assert!(e.message.contains("control character") && e.message.contains("\\u{0}"), "{e}");
}

#[test]
fn value_errors_point_at_the_line_of_the_key() {
    let e = parse("duration_s = 10.0\n\n[gains]\nK = -1.0\n").unwrap_err();
    assert_eq!((e.key.as_str(), e.line), ("gains.K", Some((4, 5))), "{e}");
    let e = parse("[[fault]]\nthruster = 2\n[[fault]]\nthruster = 1\nseverity = 2.0\n").unwrap_err();
    assert_eq!((e.key.as_str(), e.line), ("fault[1].severity", Some((5, 12))), "{e}");
    let e = parse("[initial]\neta_dot = [0.2, 0.2, nan, 0.2, 0.2, 0.2]\n").unwrap_err();
    assert_eq!((e.key.as_str(), e.line), ("initial.eta_dot[2]", Some((2, 22))), "{e}");
    let e = parse("seed = \"x\"\n").unwrap_err();
    assert_eq!((e.key.as_str(), e.line), ("seed", Some((1, 8))), "{e}");
}

#[test]
fn shown_values_are_short_and_escaped() {
    let long = "A".repeat(100_000);
    for text in [format!("method = \"{long}\"\n"), format!("duration_s = \"{long}\"\n"), format!("[current]\nkind = \"{long}\"\n")] {
        let e = parse(&text).unwrap_err();
        let shown = e.to_string();
        assert!(shown.len() < 400, "{} characters: {}", shown.len(), &shown[..400.min(shown.len())]);
        assert!(shown.contains('…'), "{shown}");
        assert!(!shown.contains(&"A".repeat(81)), "a value longer than 80 characters: {shown}");
    }
    for text in ["method = \"\\u001b[2J\\u001b[31mx\"\n", "[reference]\nkind = \"\\u0007\\r\"\n"] {
        let shown = parse(text).unwrap_err().to_string();
        assert!(!shown.chars().any(|c| c.is_control()), "control characters printed raw: {shown:?}");
        assert!(shown.contains("\\u{1b}") || shown.contains("\\u{7}"), "{shown}");
    }
}

fn load(p: &std::path::Path) -> Result<Scenario, ScenarioError> {
    Scenario::load(p.to_str().unwrap())
}

fn mkfifo(p: &std::path::Path) {
    assert!(Command::new("mkfifo").arg(p).status().unwrap().success());
}

#[test]
fn only_regular_files_of_at_most_1_mib_are_read() {
    let dir = TempDir::new("inputs-files");
    // Vehicle: a FIFO (blocked forever before), /dev/zero (2.1 GB read before), a directory, a big file.
    mkfifo(&dir.join("fifo.toml"));
    std::fs::create_dir(dir.join("adir")).unwrap();
    let big = format!("{ODIN_TOML}\n# {}\n", "x".repeat(MAX_FILE_BYTES as usize));
    dir.write("big.toml", &big);
    for (target, why) in [("fifo.toml", "named pipe"), ("/dev/zero", "character device"), ("adir", "directory"), ("big.toml", "1 MiB")] {
        let s = dir.write("s.toml", &format!("vehicle = {target:?}\n"));
        let t0 = std::time::Instant::now();
        let e = load(&s).unwrap_err();
        assert!(t0.elapsed().as_secs() < 5);
        assert_eq!(e.key, "vehicle", "{target}: {e}");
        assert!(e.message.contains(why), "{target}: {e}");
    }
    // The scenario itself.
    mkfifo(&dir.join("sfifo.toml"));
    for (p, why) in
        [(dir.join("sfifo.toml"), "named pipe"), ("/dev/zero".into(), "character device"), (dir.join("adir"), "directory"), (dir.join("big.toml"), "1 MiB")]
    {
        let e = load(&p).unwrap_err();
        assert!(e.message.contains(why), "{}: {e}", p.display());
    }
    // A symlink to a regular file is followed.
    std::os::unix::fs::symlink(odin_ftc::workspace_root().join("sim/vehicles/odin.toml"), dir.join("link.toml")).unwrap();
    let s = dir.write("s2.toml", "vehicle = \"link.toml\"\n");
    assert_eq!(load(&s).unwrap().vehicle.params, sim::scenario::odin().params);
    // Invalid UTF-8: line and column.
    let p = dir.join("bad-utf8.toml");
    std::fs::write(&p, b"duration_s = 10.0\nname = \"a\xff\"\n").unwrap();
    let e = load(&p).unwrap_err();
    assert!(e.message.contains("line 2, column 10") && e.message.contains("invalid UTF-8"), "{e}");
}

#[test]
fn vehicle_bounds_name_the_key() {
    let dir = TempDir::new("inputs-vehicle");
    let cases = [
        ("mass_kg = 123.8", "mass_kg = 1e300", "vehicle.mass_kg"),
        ("r_g_m = [0.0, 0.0, 0.0]", "r_g_m = [100.0, 0.0, 0.0]", "vehicle.r_g_m[0]"),
        ("thrust_limit_n = 200.0", "thrust_limit_n = 1e300", "vehicle.thrust_limit_n"),
        ("g_m_s2 = 9.81", "g_m_s2 = 1e9", "vehicle.g_m_s2"),
        ("name = \"odin\"", "name = \"\\u001b[2J\"", "vehicle.name"),
        ("position_m = [0.4, 0.0, 0.0]", "position_m = [1e9, 0.0, 0.0]", "vehicle.thruster[4].position_m[0]"),
    ];
    for (i, (from, to, key)) in cases.iter().enumerate() {
        assert!(ODIN_TOML.contains(from), "{from}");
        dir.write(format!("v{i}.toml"), &ODIN_TOML.replacen(from, to, 1));
        let s = dir.write(format!("s{i}.toml"), &format!("vehicle = \"v{i}.toml\"\n"));
        let e = load(&s).unwrap_err();
        assert_eq!(e.key, *key, "{e}");
        assert!(e.line.is_some() && e.source.ends_with(&format!("v{i}.toml")), "points into the vehicle file: {e}");
    }
}

fn ov(scenario: &str, set: &[&str]) -> Overrides {
    Overrides { scenario: scenario.into(), set: set.iter().map(|s| s.to_string()).collect(), ..Default::default() }
}

#[test]
fn overrides_are_validated_like_the_file() {
    let o = Overrides {
        duration_s: Some("5".into()),
        seed: Some("7".into()),
        method: Some("li2019".into()),
        ..ov("case1", &["gains.K=2.5", "fault[0].start_s=1.0", "current.kind=none", "name=variant"])
    };
    let sc = o.load().unwrap();
    assert_eq!((sc.duration_s, sc.seed, sc.method.id(), sc.gains.k, sc.name.as_str()), (5.0, 7, "li2019", 2.5, "variant"));
    assert_eq!(sc.faults[0].start_s, 1.0);
    assert_eq!(sc.current, sim::current::CurrentSpec::None);
    // The same assignment in the file gives the same scenario.
    let mut from_file = Scenario::load("case3").unwrap();
    let o3 = ov("case3", &["gains.k1_a=[1, 2, 3, 4, 5, 6]", "fault[0].thruster=3"]).load().unwrap();
    from_file.gains.k1_a = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
    assert_eq!(o3.gains, from_file.gains);
    assert_eq!(o3.faults.len(), 1);
    // Rejections name the key and the option they came from.
    let bad: [(Overrides, &str, &str); 6] = [
        (Overrides { duration_s: Some("1e9".into()), ..ov("case1", &[]) }, "duration_s", "--duration-s 1e9"),
        (Overrides { seed: Some("-1".into()), ..ov("case1", &[]) }, "seed", "--seed -1"),
        (Overrides { method: Some("pid".into()), ..ov("case1", &[]) }, "method", "--method pid"),
        (ov("case1", &["gains.K=abc"]), "gains.K", "--set gains.K=abc"),
        (ov("case1", &["bogus.x=1"]), "bogus", "--set bogus.x=1"),
        (ov("case1", &["current.speed_m_s=0.3"]), "current.speed_m_s", "--set current.speed_m_s=0.3"),
    ];
    for (o, key, origin) in bad {
        let e = o.load().unwrap_err();
        assert_eq!(e.key, key, "{e}");
        assert!(e.to_string().contains(origin), "{e}");
    }
    assert!(ov("case1", &["gains.K"]).load().is_err());
    assert!(ov("case1", &["fault[5].thruster=1"]).load().is_err());
}

#[test]
fn a_diverging_run_stops_says_why_and_exits_7() {
    let dir = TempDir::new("inputs-diverge");
    // Control period = plant step = 1 s: RK4 at 1 s blows up (NaN metrics, exit 0 before).
    let p = dir.write("d.toml", "duration_s = 10\ncontrol_period_s = 1.0\nplant_step_s = 1.0\n");
    let sc = load(&p).unwrap();
    let r = odin_ftc::run::<f64>(&sc);
    let d = r.result.diverged.clone().expect("diverged");
    assert!(d.sample >= 1 && d.sample < 10, "{d}");
    assert_eq!(r.result.metrics.samples, d.sample, "metrics cover the samples before");
    assert_eq!(r.samples.len() as u64, d.sample);
    let out = plant_sim(&["sim", "--scenario", p.to_str().unwrap(), "--json"]);
    assert_eq!(out.status.code(), Some(plant_sim::exit::DIVERGED as i32), "{}", String::from_utf8_lossy(&out.stderr));
    let m: serde_json::Map<String, Value> = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!((m["diverged"].as_bool(), m["completed"].as_bool()), (Some(true), Some(false)));
    assert_eq!(m["divergence"]["sample"].as_u64(), Some(d.sample));
    assert!(m["divergence"]["reason"].as_str().unwrap().contains("exceeds") || m["divergence"]["reason"].as_str().unwrap().contains("finite"));
    for (k, v) in &m {
        if let Some(x) = v.as_f64() {
            assert!(x.is_finite() && x.abs() < 1e300, "`{k}` = {x}");
        }
        assert!(!v.is_null(), "`{k}` is null");
    }
    assert!(String::from_utf8_lossy(&out.stderr).contains("diverged at sample"));
}

#[test]
fn an_empty_window_is_absent_with_its_reason() {
    let sc = odin_ftc::short_scenario(10.0, "");
    let r = odin_ftc::run::<f64>(&sc);
    let m = &r.result.metrics;
    assert_eq!((m.max_distance_error_after_20s_m, m.mean_distance_error_after_20s_m), (None, None));
    let j = m.to_json();
    assert!(!j.contains_key("max_distance_error_after_20s_m") && !j.contains_key("mean_distance_error_after_20s_m"));
    assert!(j["absent_metrics"]["max_distance_error_after_20s_m"].as_str().unwrap().contains("20 s"));
    let s = plant_sim::report::sim_summary(&sc, &r.result);
    assert!(!s.contains("NaN") && s.contains("no sample"), "{s}");
    // A run past 20 s has the window.
    let r = odin_ftc::run::<f64>(&odin_ftc::short_scenario(21.0, ""));
    assert!(r.result.metrics.max_distance_error_after_20s_m.is_some_and(f64::is_finite));
}

#[test]
fn plant_sim_scenario_prints_the_resolved_scenario_which_reads_back_the_same() {
    for (name, extra) in
        [("case1", vec![]), ("case2", vec!["--set", "current.kind=constant", "--duration-s", "30"]), ("case3", vec!["--set", "reference.kind=hold"])]
    {
        let mut args = vec!["scenario", name];
        args.extend(extra.iter());
        let out = plant_sim(&args);
        assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
        let text = String::from_utf8(out.stdout).unwrap();
        for k in ["duration_s", "control_period_s", "[initial]", "[reference]", "[current]", "[gains]", "k1_units", "K = "] {
            assert!(text.contains(k), "`{k}` missing:\n{text}");
        }
        let back = Scenario::from_str(&text, name, None).unwrap();
        let mut args = args.clone();
        args.remove(0);
        let o = Overrides {
            scenario: name.into(),
            duration_s: extra.iter().position(|a| *a == "--duration-s").map(|i| extra[i + 1].to_string()),
            set: extra.iter().enumerate().filter(|(_, a)| **a == "--set").map(|(i, _)| extra[i + 1].to_string()).collect(),
            ..Default::default()
        };
        assert_eq!(back, o.load().unwrap(), "{name}");
    }
    let out = plant_sim(&["scenario", "case1", "--set", "duration_s=1e9"]);
    assert_eq!(out.status.code(), Some(plant_sim::exit::SCENARIO_REJECTED as i32));
}

#[test]
fn resources_follow_the_documented_formula() {
    // docs/scenario.md: 16 N bytes of metrics, plus one sample of this size per control sample with --out.
    assert_eq!(std::mem::size_of::<sim::Sample>(), SAMPLE_BYTES);
    assert_eq!(sim::scenario::MAX_SAMPLES * sim::scenario::MAX_SUBSTEPS.min(27), 9_720_000);
}

/// `size_of::<sim::Sample>()`, as docs/scenario.md states it.
const SAMPLE_BYTES: usize = 664;

use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    /// Any text: a scenario or an error, never a panic; the error is printable and short.
    #[test]
    fn the_parser_never_panics_on_any_text(text in "\\PC{0,200}") {
        if let Err(e) = parse(&text) {
            prop_assert!(!e.to_string().chars().any(|c| c.is_control()));
        }
    }

    /// Case 1 with one line replaced by random key = value text.
    #[test]
    fn the_parser_never_panics_on_mutated_case1(line in 0usize..40, key in "[a-z_\\[\\]0-9.]{0,16}", value in "[-+0-9.eE\"a-z\\[\\], ]{0,24}") {
        let text: String = sim::scenario::BUILTIN[0].1.lines().enumerate()
            .map(|(i, l)| if i == line { format!("{key} = {value}\n") } else { format!("{l}\n") }).collect();
        if let Ok(sc) = parse(&text) {
            prop_assert!(sc.samples() <= sim::scenario::MAX_SAMPLES);
            prop_assert!(sc.samples() * sc.substeps() <= sim::scenario::MAX_PLANT_STEPS);
        }
    }

    /// Overrides with random paths and values never panic.
    #[test]
    fn overrides_never_panic(key in "[a-z_\\[\\]0-9.]{0,20}", value in "\\PC{0,20}") {
        let _ = ov("case1", &[&format!("{key}={value}")]).load();
    }

    /// The frame decoders: any bytes are refused or accepted, never a panic
    /// (a valid configuration frame with random bytes flipped, and random state/command/ack bytes).
    #[test]
    fn the_frame_decoders_never_panic(nonce in any::<u64>(), flips in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..16), raw in proptest::collection::vec(any::<u8>(), 256)) {
        use shared::frame::{CommandFrame, ConfigAck, ConfigFrame, StateFrame, ACK_BYTES, COMMAND_BYTES, STATE_BYTES};
        let cfg = Scenario::load("case1").unwrap().controller_config();
        let mut bytes = cfg.to_frame(nonce).to_bytes();
        let n = bytes.len();
        for (at, x) in flips {
            bytes[at % n] ^= x;
        }
        let fr = ConfigFrame::from_bytes(&bytes);
        if let Ok(c) = controller::Config::<f64>::from_frame(&fr) {
            prop_assert!(c.validate().is_ok());
        }
        let _ = StateFrame::from_bytes(raw[..STATE_BYTES].try_into().unwrap());
        let _ = CommandFrame::from_bytes(raw[..COMMAND_BYTES].try_into().unwrap());
        let _ = ConfigAck::from_bytes(raw[..ACK_BYTES].try_into().unwrap()).reason_str().len();
    }
}

/// Item 8, one place per key: the gains are defined once (`define_gains!` in
/// controller/src/config.rs). Each key of `Gains::KEYS`, set in a scenario's
/// `[gains]` table, changes exactly its own words of the configuration
/// frame, at the offset its place in `KEYS` gives (rebuilt here by adding up
/// the widths), survives the frame round trip, and `plant-sim scenario`
/// prints it back.
#[test]
fn each_gain_key_moves_exactly_its_own_frame_words() {
    use controller::{GainValue, Gains, GAIN_WORDS};
    // A valid value other than the paper's for each key (L and p keep L/p in (1, 2) and psi above it).
    let other: &[(&str, &str)] = &[
        ("K", "2.5"),
        ("alpha1", "0.7"),
        ("beta1", "0.3"),
        ("beta2", "0.08"),
        ("sigma1", "1.5"),
        ("sigma2", "0.5"),
        ("psi", "8.0"),
        ("L", "8.0"),
        ("p", "5.0"),
        ("eps", "0.002"),
        ("k2", "0.002"),
        ("f", "3.0"),
        ("k1_a", "[100.0, 110.0, 120.0, 20.0, 21.0, 130.0]"),
        ("k1_b_scale", "0.4"),
        ("t1", "4.0"),
        ("t2", "50.0"),
        ("t3", "100.0"),
    ];
    assert_eq!(Gains::<f64>::KEYS.to_vec(), other.iter().map(|(k, _)| *k).collect::<Vec<_>>(), "a gain was added: give it a value here");
    let base = parse_ok("").controller_config().to_frame(1).gains;
    assert_eq!(base.len(), GAIN_WORDS);
    let mut at = 0;
    for ((key, value), (vkey, v)) in other.iter().zip(Gains::<f64>::paper().values()) {
        assert_eq!(key, &vkey);
        let width = match v {
            GainValue::One(_) => 1,
            GainValue::Six(_) => 6,
        };
        let sc = parse_ok(&format!("[gains]\n{key} = {value}\n"));
        let words = sc.controller_config().to_frame(1).gains;
        let changed: Vec<usize> = (0..GAIN_WORDS).filter(|&i| words[i].to_bits() != base[i].to_bits()).collect();
        let want: Vec<usize> = if *key == "k1_a" { (at..at + 6).collect() } else { vec![at] };
        assert_eq!(changed, want, "{key}");
        let back = controller::Config::<f64>::from_frame(&shared::frame::ConfigFrame::from_bytes(&sc.controller_config().to_frame(1).to_bytes())).unwrap();
        assert_eq!(back.gains, sc.gains, "{key}");
        assert!(sc.to_toml().contains(&format!("\n{key} = {value}\n")), "{key}: not printed back as `{key} = {value}`");
        at += width;
    }
    assert_eq!(at, GAIN_WORDS);
}

/// The committed seed corpus of the cargo-fuzz targets (fuzz/corpus/, made
/// by fuzz/seeds.py) is what the decoders accept: the fuzzers start from
/// whole frames, past the checksum and CRC, not from noise.
#[test]
fn the_fuzz_seed_corpus_decodes() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus");
    for case in ["case1", "case2", "case3"] {
        let text = std::fs::read_to_string(dir.join(format!("scenario/{case}.toml"))).unwrap();
        assert_eq!(parse_ok(&text).controller_config(), Scenario::load(case).unwrap().controller_config(), "{case}");
    }
    let cfg: [u8; shared::frame::CONFIG_BYTES] = std::fs::read(dir.join("frame/config-case1.bin")).unwrap().try_into().unwrap();
    let cfg = controller::Config::<f64>::from_frame(&shared::frame::ConfigFrame::from_bytes(&cfg)).unwrap();
    assert_eq!(cfg.method, controller::Method::FtesoFtcPam);
    // Sealed under the fuzz key (the SipHash paper's, 00 01 … 0f: fuzz/seeds.py), in the configuration's session.
    let mut rx = shared::serial::Rx::keyed(shared::auth::Key(core::array::from_fn(|i| i as u8)), None);
    let kinds: Vec<shared::serial::Kind> =
        std::fs::read(dir.join("serial/config-state.bin")).unwrap().into_iter().filter_map(|b| rx.push(b)).map(|r| r.unwrap().1.kind()).collect();
    assert_eq!(kinds, [shared::serial::Kind::Config, shared::serial::Kind::State, shared::serial::Kind::StatsRequest]);
    assert_eq!(rx.stats.faults(), 0);
    // A board takes them as a run: the State is sealed in the run session
    // fuzz/seeds.py computes (Key::run_session(p, Key::derived_nonce(p, 0))).
    struct Take;
    impl shared::serial::Controller for Take {
        fn configure(&mut self, _: &shared::frame::ConfigFrame, _: &mut [u8; shared::serial::REASON_BYTES]) -> bool {
            true
        }
        fn step(&mut self, st: &shared::frame::StateFrame) -> shared::serial::Command {
            shared::serial::Command { seq: st.seq, ..Default::default() }
        }
    }
    let mut dev = shared::serial::Device::new(Ok(shared::auth::Key(core::array::from_fn(|i| i as u8))));
    let mut out = [0u8; shared::serial::MAX_WIRE];
    let mut back = shared::serial::Rx::keyed(shared::auth::Key(core::array::from_fn(|i| i as u8)), None);
    let mut answers = Vec::new();
    for b in std::fs::read(dir.join("serial/config-state.bin")).unwrap() {
        let n = dev.on_byte(b, &mut Take, &mut out);
        answers.extend(out[..n].iter().filter_map(|&x| back.push(x)).map(|r| r.unwrap().1.kind()));
    }
    assert_eq!(answers, [shared::serial::Kind::Ack, shared::serial::Kind::Command, shared::serial::Kind::Stats]);
    assert_eq!(dev.rx.stats.faults(), 0);
}
