//! Issue 20 item 10, "every number bounded": every option value out of
//! range on every subcommand is exit 2 naming the option — never exit 6 for
//! an option of its own, never a panic, never a hang — and a gain that
//! cannot work is a rejected scenario (exit 6) naming the key. One table over
//! every subcommand; each row is a real `plant-sim` (or `controller`)
//! process, bounded in time so that a hang fails its row, not the suite.
//!
//! Measured before (issue 20): `sim --method pam`, `--duration-s -5`,
//! `--seed abc` exit 6; `hil --deadline-us` over the period exit 6;
//! `--spin-us` equal to the period accepted; `--bind` with iceoryx2 silently
//! ignored; `jitter --duration-s 1e12` panicked (exit 101); `jitter
//! --period-us` / `--timer-slack-ns` at u64 max hung; `jitter --cpu N` with N
//! not online ran; `sigma2 = 5e-324` ran with 100 % zero thrust, exit 0.

use odin_ftc::{controller_bin, plant_sim_bin, wait_with_timeout, TempDir};
use std::process::{Command, Stdio};
use std::time::Duration;

const U64_MAX: &str = "18446744073709551615";

/// A CPU number that is not online here (one past the highest online).
fn offline_cpu() -> String {
    let online = std::fs::read_to_string("/sys/devices/system/cpu/online").expect("read /sys/devices/system/cpu/online");
    let max = online.trim().split([',', '-']).filter_map(|s| s.parse::<usize>().ok()).max().expect("an online CPU");
    (max + 1).to_string()
}

/// Runs `bin args` (stdin closed) for at most 60 s: a hang fails the row.
fn run(bin: &std::path::Path, args: &[String]) -> std::process::Output {
    let child = Command::new(bin).args(args).stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("spawn");
    wait_with_timeout(child, Duration::from_secs(60)).0
}

#[test]
fn every_out_of_range_option_is_exit_2_naming_it_and_unusable_gains_exit_6() {
    let dir = TempDir::new("cli-bounds");
    let out = dir.path().to_str().unwrap().to_string();
    let key = dir.write("run.key", "00112233445566778899aabbccddeeff\n");
    std::fs::set_permissions(&key, std::os::unix::fs::PermissionsExt::from_mode(0o600)).unwrap();
    let denormal = dir.write("denormal.toml", "[gains]\nsigma2 = 5e-324\n");
    let cpu = offline_cpu();
    let jitter = |extra: &[&str]| -> Vec<String> {
        let mut v: Vec<String> =
            vec!["jitter".into(), "--out".into(), format!("{out}/jitter"), "--controller-bin".into(), controller_bin().display().to_string()];
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    let p = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<String>>();
    use plant_sim::exit::{SCENARIO_REJECTED as REJ, USAGE};
    // (arguments, exit code, what stderr must name)
    let rows: Vec<(Vec<String>, u8, &str)> = vec![
        // sim: the options of its own are usage errors, a scenario key is a rejected scenario.
        (p(&["sim", "--scenario", "case1", "--method", "pam"]), USAGE, "--method pam"),
        (p(&["sim", "--scenario", "case1", "--duration-s", "-5"]), USAGE, "--duration-s -5"),
        (p(&["sim", "--scenario", "case1", "--seed", "abc"]), USAGE, "--seed abc"),
        (p(&["sim", "--scenario", "case1", "--duration-s", "1e9"]), USAGE, "--duration-s 1e9"),
        (p(&["sim", "--scenario", "case1", "--precision", "f16"]), USAGE, "--precision"),
        (p(&["sim", "--scenario", "case1", "--set", "gains.sigma2=5e-324"]), REJ, "gains.sigma2"),
        (p(&["sim", "--scenario", "case1", "--set", "gains.K=1e-320"]), REJ, "gains.K"),
        (p(&["sim", "--scenario", "case1", "--set", "gains.k1_a=[125, 125, 1e-310, 25, 25, 125]"]), REJ, "gains.k1_a"),
        (p(&["sim", "--scenario", denormal.to_str().unwrap()]), REJ, "gains.sigma2"),
        // scenario
        (p(&["scenario", "case1", "--seed", "abc"]), USAGE, "--seed abc"),
        (p(&["scenario", "case1", "--method", "pam"]), USAGE, "--method pam"),
        (p(&["scenario", "case1", "--duration-s", "-5"]), USAGE, "--duration-s -5"),
        (p(&["scenario", "case1", "--set", "gains.sigma2=5e-324"]), REJ, "gains.sigma2"),
        // montecarlo, table1, report, mcu
        (p(&["montecarlo", "--scenario", "case1", "--runs", "2", "--method", "pam"]), USAGE, "--method pam"),
        (p(&["montecarlo", "--scenario", "case1", "--runs", "0"]), USAGE, "--runs"),
        (p(&["montecarlo", "--scenario", "case1", "--runs", "2", "--jobs", "0"]), USAGE, "--jobs"),
        (p(&["table1", "--runs", "1"]), USAGE, "--runs"),
        (p(&["report", "--jobs", "0"]), USAGE, "--jobs"),
        (p(&["mcu", "--steps", "abc"]), USAGE, "--steps"),
        // hil: scenario options, options over the period, options of another transport
        (p(&["hil", "--scenario", "case1", "--method", "pam"]), USAGE, "--method pam"),
        (p(&["hil", "--scenario", "case1", "--seed", "abc"]), USAGE, "--seed abc"),
        (p(&["hil", "--scenario", "case1", "--duration-s", "-5"]), USAGE, "--duration-s -5"),
        (p(&["hil", "--scenario", "case1", "--mode", "realtime", "--deadline-us", "20000"]), USAGE, "--deadline-us"),
        (p(&["hil", "--scenario", "case1", "--mode", "realtime", "--spin-us", "10000"]), USAGE, "--spin-us"),
        (p(&["hil", "--scenario", "case1", "--mode", "realtime", "--spin-us", "20000"]), USAGE, "--spin-us"),
        (p(&["hil", "--scenario", "case1", "--transport", "iceoryx2", "--bind", "127.0.0.1:0"]), USAGE, "--bind"),
        (p(&["hil", "--scenario", "case1", "--transport", "zenoh", "--bind", "127.0.0.1:0"]), USAGE, "--bind"),
        (p(&["hil", "--scenario", "case1", "--transport", "udp", "--listen", "tcp/127.0.0.1:7447"]), USAGE, "--listen"),
        (p(&["hil", "--scenario", "case1", "--cpu", &cpu]), USAGE, "--cpu"),
        (p(&["hil", "--scenario", "case1", "--set", "gains.sigma2=5e-324"]), REJ, "gains.sigma2"),
        // serve
        (p(&["serve", "--scenario", "case1", "--seed", "abc"]), USAGE, "--seed abc"),
        (p(&["serve", "--scenario", "case1", "--transport", "iceoryx2", "--bind", "127.0.0.1:0"]), USAGE, "--bind"),
        (p(&["serve", "--scenario", "case1", "--mode", "realtime", "--deadline-us", "10001"]), USAGE, "--deadline-us"),
        // jitter: its own arithmetic, the scenario's bounds, CPUs online
        (jitter(&["--duration-s", "1e12"]), USAGE, "--duration-s"),
        (jitter(&["--duration-s", "nan"]), USAGE, "--duration-s"),
        (jitter(&["--period-us", U64_MAX]), USAGE, "--period-us"),
        (jitter(&["--period-us", "10"]), USAGE, "--period-us"),
        (jitter(&["--timer-slack-ns", U64_MAX]), USAGE, "--timer-slack-ns"),
        (jitter(&["--spin-us", U64_MAX]), USAGE, "--spin-us"),
        (jitter(&["--deadline-us", U64_MAX]), USAGE, "--deadline-us"),
        (jitter(&["--warmup-cycles", U64_MAX]), USAGE, "--warmup-cycles"),
        (jitter(&["--duration-s", "3600", "--period-us", "10"]), USAGE, "--period-us"),
        // Issue 27 lifted the 360 000-cycle cap (a phase's memory no longer grows with its cycles; tests/jitter_long.rs).
        (jitter(&["--cycles", "0"]), USAGE, "--cycles"),
        (jitter(&["--cycles", U64_MAX]), USAGE, "--cycles"),
        (jitter(&["--cpu", &cpu]), USAGE, "--cpu"),
        (jitter(&["--peer-cpu", &cpu]), USAGE, "--peer-cpu"),
        (jitter(&["--scenario", denormal.to_str().unwrap()]), REJ, "gains.sigma2"),
    ];
    let mut failures = Vec::new();
    for (args, code, needle) in &rows {
        let o = run(&plant_sim_bin(), args);
        let err = String::from_utf8_lossy(&o.stderr);
        if o.status.code() != Some(*code as i32) || !err.contains(needle) || err.contains("panicked") {
            failures.push(format!("plant-sim {}: expected exit {code} naming `{needle}`, got {:?}:\n{err}", args.join(" "), o.status.code()));
        }
    }
    // controller run: an option of another transport is a usage error too.
    let k = key.to_str().unwrap();
    for (args, needle) in [
        (p(&["run", "--transport", "iceoryx2", "--run-id", "bounds", "--key-file", k, "--connect", "127.0.0.1:9"]), "--connect"),
        (p(&["run", "--transport", "udp", "--connect", "127.0.0.1:9", "--key-file", k, "--listen", "tcp/127.0.0.1:9"]), "--listen"),
    ] {
        let o = run(&controller_bin(), &args);
        let err = String::from_utf8_lossy(&o.stderr);
        if o.status.code() != Some(2) || !err.contains(needle) {
            failures.push(format!("controller {}: expected exit 2 naming `{needle}`, got {:?}:\n{err}", args.join(" "), o.status.code()));
        }
    }
    assert!(failures.is_empty(), "{} of {} rows failed:\n{}", failures.len(), rows.len() + 2, failures.join("\n"));
}

/// The bound on gains is on the smallest normal `f32`, not a guess at the
/// law: small but normal gains still run (the controller runs `f32` too).
#[test]
fn small_normal_gains_still_run() {
    for set in ["gains.sigma2=1e-30", "gains.k2=0"] {
        let o = run(&plant_sim_bin(), &["sim", "--scenario", "case1", "--duration-s", "1", "--json", "--set", set].map(String::from));
        assert_eq!(o.status.code(), Some(0), "{set}: {}", String::from_utf8_lossy(&o.stderr));
    }
}
