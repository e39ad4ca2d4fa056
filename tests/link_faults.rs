//! The link fault injector, per kind and direction, over the in-memory port
//! pair with a real `controller::Controller` on a thread at the other end:
//! what the plant (or, for state frames, the controller) observes must equal
//! what the injector says it injected; the same seed gives the same faults;
//! and a closed loop through the injector reacts as the miss policy says.

use controller::{Config, Controller};
use link::faults::{FaultCounts, FaultyPort, LinkFaults};
use link::loopback::{self, LoopController, LoopPlant};
use link::rt::now_ns;
use link::{ControllerPort, PlantPort};
use odin_ftc::builtin;
use plant_sim::remote::{Mode, Options, Remote};
use shared::frame::{status, CommandFrame, ConfigAck, ConfigFrame, StateFrame, STATE_FLAG_LAST};
use sim::{self, Collect, InProcess, MissPolicy};
use std::thread::JoinHandle;
use std::time::Duration;

const MS: u64 = 1_000_000;

fn config_frame() -> ConfigFrame {
    builtin("case1").controller_config().to_frame(0x5eed)
}

/// The controller end: answers every state it gets with a real controller
/// (`fresh`: a new controller per state, so a command depends on its state
/// alone) and returns the states it saw, in order.
fn serve(mut port: LoopController, fresh: bool) -> JoinHandle<Vec<StateFrame>> {
    std::thread::spawn(move || {
        let cfg = port.recv_config_until(now_ns() + 5_000 * MS).unwrap().expect("a configuration");
        let c = Config::<f64>::from_frame(&cfg).expect("valid configuration");
        port.send_ack(&ConfigAck::answer(&cfg, true, std::process::id() as u64, cfg.precision, cfg.wait, "", "")).unwrap();
        let mut ctrl = Controller::new(c).unwrap();
        let mut seen = Vec::new();
        // Until the plant's end is dropped (a disconnected channel is an error).
        while let Ok(got) = port.recv_state_until(now_ns() + 10_000 * MS) {
            let Some(st) = got else { break };
            seen.push(st);
            let cmd = if fresh { controller::respond(&mut Controller::new(c).unwrap(), &st) } else { controller::respond(&mut ctrl, &st) };
            if port.send_command(&cmd).is_err() {
                break;
            }
        }
        seen
    })
}

/// A state that differs at every sample (no plant needed to test a link).
fn state(k: u64) -> StateFrame {
    let t = k as f64 * 0.01;
    let eta = [0.3 * (0.5 * t).sin(), 0.2 * t.cos(), 0.1 * t, 0.01 * t.sin(), 0.02 * t.cos(), 0.05 * t];
    let nu = [0.1 + 0.01 * t, 0.02 * t.sin(), 0.01, 0.001 * t, 0.0, 0.01 * t.cos()];
    StateFrame::new(k, eta, nu)
}

fn handshake(p: &mut impl PlantPort) {
    let cfg = config_frame();
    let end = now_ns() + 5_000 * MS;
    loop {
        p.send_config(&cfg).unwrap();
        if let Some(a) = p.poll_ack().unwrap() {
            assert_eq!(a.accepted, 1, "{}", a.reason_str());
            return;
        }
        assert!(now_ns() < end, "no acknowledgement");
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
}

/// A command as the plant got it: when, and during which sample's wait.
#[derive(Clone, Copy, Debug)]
struct Got {
    cmd: CommandFrame,
    /// Arrival minus the state's send time (ns).
    rtt_ns: u64,
}

/// What a run of `n` samples through the injector gave.
struct Trace {
    /// Every command in arrival order.
    got: Vec<Got>,
    /// The states the controller saw, in order.
    seen: Vec<StateFrame>,
    counts: FaultCounts,
    held_at_end: (usize, usize),
}

/// Sends states 0..n, each time waiting up to `wait_ms` for its command,
/// then drains stragglers.
fn drive(faults: LinkFaults, n: u64, wait_ms: u64, fresh: bool) -> Trace {
    let (plant, ctl): (LoopPlant, LoopController) = loopback::pair();
    let server = serve(ctl, fresh);
    let mut p = FaultyPort::new(plant, faults);
    handshake(&mut p);
    let mut sent = vec![0u64; n as usize];
    let mut got = Vec::new();
    let mut record = |c: CommandFrame, sent: &[u64]| {
        let at = now_ns();
        got.push(Got { cmd: c, rtt_ns: at - sent[c.seq as usize] });
    };
    for k in 0..n {
        let mut st = state(k);
        if k + 1 == n {
            st.flags |= STATE_FLAG_LAST;
        }
        sent[k as usize] = now_ns();
        st.sent_ns = sent[k as usize];
        p.send_state(&st).unwrap();
        let end = sent[k as usize] + wait_ms * MS;
        while let Some(c) = p.recv_command_until(end).unwrap() {
            let seq = c.seq;
            record(c, &sent);
            if seq == k {
                break;
            }
        }
    }
    let end = now_ns() + 2 * wait_ms * MS;
    while let Some(c) = p.recv_command_until(end).unwrap() {
        record(c, &sent);
    }
    let counts = p.counts();
    let held_at_end = p.in_flight();
    drop(p);
    let seen = server.join().unwrap();
    Trace { got, seen, counts, held_at_end }
}

fn per_seq(t: &Trace, n: u64) -> Vec<usize> {
    let mut v = vec![0usize; n as usize];
    for g in &t.got {
        v[g.cmd.seq as usize] += 1;
    }
    v
}

fn parse(text: &str) -> LinkFaults {
    sim::link_keys::from_toml_str(text, "test").unwrap()
}

/// Reference answers: a controller of our own fed the true states.
fn shadow(n: u64, fresh: bool) -> Vec<CommandFrame> {
    let c = Config::<f64>::from_frame(&config_frame()).unwrap();
    let mut ctrl = Controller::new(c).unwrap();
    (0..n)
        .map(|k| {
            let mut st = state(k);
            if k + 1 == n {
                st.flags |= STATE_FLAG_LAST;
            }
            if fresh {
                controller::respond(&mut Controller::new(c).unwrap(), &st)
            } else {
                controller::respond(&mut ctrl, &st)
            }
        })
        .collect()
}

fn same_payload(a: &CommandFrame, b: &CommandFrame) -> bool {
    a.u.iter().chain(a.z2hat.iter()).zip(b.u.iter().chain(b.z2hat.iter())).all(|(x, y)| x.to_bits() == y.to_bits()) && a.status == b.status
}

const N: u64 = 200;

#[test]
fn without_faults_every_command_arrives_once_and_is_the_controllers_own() {
    let t = drive(LinkFaults::default(), N, 1000, false);
    assert_eq!(t.counts, FaultCounts::default());
    assert_eq!(per_seq(&t, N), vec![1; N as usize]);
    let want = shadow(N, false);
    for g in &t.got {
        assert!(same_payload(&g.cmd, &want[g.cmd.seq as usize]), "seq {}", g.cmd.seq);
    }
    assert_eq!(t.seen.len(), N as usize);
}

#[test]
fn dropped_frames_are_missing_on_the_other_side() {
    let t = drive(parse("seed = 7\ndrop_command_rate = 0.1"), N, 20, false);
    let missing = per_seq(&t, N).iter().filter(|&&c| c == 0).count() as u64;
    assert!(t.counts.dropped_commands > 5, "{:?}", t.counts);
    assert_eq!(missing, t.counts.dropped_commands);
    assert_eq!(t.counts.total(), t.counts.dropped_commands);
    assert_eq!(t.seen.len() as u64, N, "states are not touched");

    let t = drive(parse("seed = 7\ndrop_state_rate = 0.1"), N, 20, false);
    let missing = per_seq(&t, N).iter().filter(|&&c| c == 0).count() as u64;
    assert!(t.counts.dropped_states > 5, "{:?}", t.counts);
    assert_eq!(missing, t.counts.dropped_states);
    assert_eq!(N - t.seen.len() as u64, t.counts.dropped_states);
}

#[test]
fn a_window_hits_exactly_the_frames_inside_it() {
    // h_c = 10 ms: [0.195, 0.395) s is samples 20..=39.
    let t = drive(parse("drop_command_window_s = [0.195, 0.395]"), 60, 10, false);
    let per = per_seq(&t, 60);
    let missing: Vec<usize> = (0..60).filter(|&k| per[k] == 0).collect();
    assert_eq!(missing, (20..40).collect::<Vec<_>>());
    assert_eq!(t.counts.dropped_commands, 20);
}

#[test]
fn duplicated_frames_arrive_twice() {
    for (text, dir) in [("seed = 3\nduplicate_command_rate = 0.15", "command"), ("seed = 3\nduplicate_state_rate = 0.15", "state")] {
        let t = drive(parse(text), N, 50, false);
        let twice = per_seq(&t, N).iter().filter(|&&c| c == 2).count() as u64;
        let injected = if dir == "command" { t.counts.duplicated_commands } else { t.counts.duplicated_states };
        assert!(injected > 5, "{dir}: {:?}", t.counts);
        assert_eq!(twice, injected, "{dir}");
        assert!(per_seq(&t, N).iter().all(|&c| c == 1 || c == 2), "{dir}");
        if dir == "state" {
            assert_eq!(t.seen.len() as u64, N + injected);
        }
    }
}

#[test]
fn reordered_frames_arrive_after_their_successor() {
    for (text, dir) in [("seed = 5\nreorder_command_rate = 0.1", "command"), ("seed = 5\nreorder_state_rate = 0.1", "state")] {
        let t = drive(parse(text), N, 5, false);
        let injected = if dir == "command" { t.counts.reordered_commands } else { t.counts.reordered_states };
        let held = if dir == "command" { t.held_at_end.1 } else { t.held_at_end.0 };
        assert!(injected > 5, "{dir}: {:?}", t.counts);
        // Inversions: a command whose seq is below one that arrived before it.
        let mut max = None;
        let mut inversions = 0u64;
        for g in &t.got {
            if max.is_some_and(|m| g.cmd.seq < m) {
                inversions += 1;
            }
            max = max.max(Some(g.cmd.seq));
        }
        assert_eq!(inversions + held as u64, injected, "{dir}: held {held}");
        if dir == "state" {
            let inv = t.seen.windows(2).filter(|w| w[1].seq < w[0].seq).count() as u64;
            assert_eq!(inv + held as u64, injected);
        }
    }
}

#[test]
fn delayed_frames_arrive_late_by_the_delay() {
    let d = 40;
    for (text, dir) in [
        (format!("seed = 9\ndelay_command_ms = {d}\ndelay_command_rate = 0.1"), "command"),
        (format!("seed = 9\ndelay_state_ms = {d}\ndelay_state_rate = 0.1"), "state"),
    ] {
        let t = drive(parse(&text), 120, 3 * d, false);
        let injected = if dir == "command" { t.counts.delayed_commands } else { t.counts.delayed_states };
        assert!(injected > 4, "{dir}: {:?}", t.counts);
        let late = t.got.iter().filter(|g| g.rtt_ns >= d * MS).count() as u64;
        assert_eq!(late, injected, "{dir}");
        assert_eq!(per_seq(&t, 120), vec![1; 120], "{dir}: a delay loses nothing");
    }
    // Random delay: every delayed frame within [d, d + jitter] (plus scheduling slack).
    let t = drive(parse("seed = 2\ndelay_command_ms = 30\ndelay_command_jitter_ms = 30"), 40, 150, false);
    assert_eq!(t.counts.delayed_commands, 40);
    let rtts: Vec<u64> = t.got.iter().map(|g| g.rtt_ns / MS).collect();
    assert!(rtts.iter().all(|&r| (30..=80).contains(&r)), "{rtts:?}");
    assert!(rtts.iter().max().unwrap() - rtts.iter().min().unwrap() >= 10, "the jitter is random: {rtts:?}");
}

#[test]
fn corrupted_commands_differ_from_the_controllers_answer() {
    let want = shadow(N, false);
    let t = drive(parse("seed = 11\ncorrupt_command_rate = 0.1\ncorrupt_command_bits = 2"), N, 50, false);
    let bad = t.got.iter().filter(|g| !same_payload(&g.cmd, &want[g.cmd.seq as usize])).count() as u64;
    assert!(t.counts.corrupted_commands > 5, "{:?}", t.counts);
    assert_eq!(bad, t.counts.corrupted_commands);

    let t = drive(parse("seed = 11\ncorrupt_command_rate = 0.1\ncorrupt_command_mode = \"nan\""), N, 50, false);
    let nan = t.got.iter().filter(|g| g.cmd.u.iter().chain(g.cmd.z2hat.iter()).any(|x| x.is_nan())).count() as u64;
    assert!(t.counts.corrupted_commands > 5);
    assert_eq!(nan, t.counts.corrupted_commands);
}

#[test]
fn corrupted_states_reach_the_controller_corrupted() {
    let t = drive(parse("seed = 13\ncorrupt_state_rate = 0.1\ncorrupt_state_bits = 3"), N, 50, false);
    let bad = t.seen.iter().filter(|s| s.eta != state(s.seq).eta || s.nu != state(s.seq).nu).count() as u64;
    assert!(t.counts.corrupted_states > 5, "{:?}", t.counts);
    assert_eq!(bad, t.counts.corrupted_states);
    // The headers are untouched: every state still gets its own answer.
    assert_eq!(per_seq(&t, N), vec![1; N as usize]);

    // NaN in a state: the controller refuses it, and the plant sees that refusal.
    let t = drive(parse("seed = 13\ncorrupt_state_rate = 0.1\ncorrupt_state_mode = \"nan\""), N, 50, false);
    let refused = t.got.iter().filter(|g| g.cmd.status & status::INVALID_INPUT != 0).count() as u64;
    assert!(t.counts.corrupted_states > 5);
    assert_eq!(refused, t.counts.corrupted_states);
}

#[test]
fn a_frozen_state_is_the_last_fresh_one_repeated() {
    // Samples 40..=59 frozen: the controller sees state 39's pose twenty times.
    let t = drive(parse("freeze_state_window_s = [0.395, 0.595]"), 80, 50, true);
    assert_eq!(t.counts.frozen_states, 20);
    let stale: Vec<u64> = t.seen.iter().filter(|s| s.eta != state(s.seq).eta).map(|s| s.seq).collect();
    assert_eq!(stale, (40..60).collect::<Vec<_>>());
    assert!(t.seen.iter().filter(|s| (40..60).contains(&s.seq)).all(|s| s.eta == state(39).eta && s.nu == state(39).nu));
    // What the plant sees: for those samples the answer to state 39's pose, not to the true one.
    let want = shadow(80, true);
    let differ = t.got.iter().filter(|g| !same_payload(&g.cmd, &want[g.cmd.seq as usize])).count() as u64;
    assert_eq!(differ, 20);

    let want = shadow(N, false);
    let t = drive(parse("seed = 4\nfreeze_command_rate = 0.1"), N, 50, false);
    let stale = t.got.iter().filter(|g| !same_payload(&g.cmd, &want[g.cmd.seq as usize])).count() as u64;
    assert!(t.counts.frozen_commands > 5, "{:?}", t.counts);
    assert_eq!(stale, t.counts.frozen_commands);
}

#[test]
fn the_same_seed_gives_the_same_faults_and_another_seed_others() {
    let text = |seed: u64| format!("seed = {seed}\ndrop_command_rate = 0.2\nduplicate_state_rate = 0.1\ncorrupt_command_rate = 0.1\nfreeze_state_rate = 0.05");
    let pattern = |t: &Trace| (t.counts, per_seq(t, 100), t.got.iter().map(|g| (g.cmd.seq, g.cmd.u.map(f64::to_bits))).collect::<Vec<_>>());
    let a = drive(parse(&text(1)), 100, 20, true);
    let b = drive(parse(&text(1)), 100, 20, true);
    let c = drive(parse(&text(2)), 100, 20, true);
    assert_eq!(pattern(&a), pattern(&b));
    assert_ne!(pattern(&a).1, pattern(&c).1);
    // Enabling another kind does not shift a kind's own draws.
    let only = drive(parse("seed = 1\ndrop_command_rate = 0.2"), 100, 20, true);
    let missing = |t: &Trace| per_seq(t, 100).iter().enumerate().filter(|(_, &c)| c == 0).map(|(k, _)| k).collect::<Vec<_>>();
    let mixed = drive(parse("seed = 1\ndrop_command_rate = 0.2\nreorder_command_rate = 0.3\ndelay_state_ms = 1\ndelay_state_rate = 0.5"), 100, 20, true);
    // (The last command may be held for good by a reorder: it has no successor.)
    let before_last = |v: Vec<usize>| v.into_iter().filter(|&k| k < 99).collect::<Vec<_>>();
    assert_eq!(before_last(missing(&only)), before_last(missing(&mixed)));
    assert_eq!(only.counts.dropped_commands, mixed.counts.dropped_commands);
}

fn closed_loop(faults: LinkFaults) -> (sim::RunResult, Vec<sim::Sample>, FaultCounts) {
    let sc = odin_ftc::short_scenario(1.0, "");
    let (plant, ctl) = loopback::pair();
    let server = serve(ctl, false);
    // The plant side of every two-process run (handshake, lock-step waits,
    // the injector's lost frames as misses), over the in-memory pair.
    let opt = Options { mode: Mode::Lockstep, period_ns: 10 * MS, deadline_ns: 5 * MS, peer_timeout_ns: 5_000 * MS, spin_ns: 0 };
    let frame = sc.controller_config().to_frame(1);
    let mut link = Remote::start(FaultyPort::new(plant, faults), opt, frame, None, Duration::from_secs(5), sc.samples() as usize).unwrap();
    let mut hooks = Collect::default();
    let r = sim::run(&sc, &mut link, &mut hooks, MissPolicy::default(), &now_ns).unwrap();
    let counts = link.port().counts();
    link.finish(Duration::ZERO);
    drop(link);
    server.join().unwrap();
    (r, hooks.0, counts)
}

#[test]
fn a_closed_loop_through_the_injector_misses_exactly_the_dropped_commands() {
    let sc = odin_ftc::short_scenario(1.0, "");
    let mut ip = InProcess::<f64>::new(&sc).unwrap();
    let mut hooks = Collect::default();
    sim::run(&sc, &mut ip, &mut hooks, MissPolicy::default(), &sim::no_clock).unwrap();
    let reference = hooks.0;

    // No faults: the loopback and the pass-through injector change nothing, bit for bit.
    let (r, s, c) = closed_loop(LinkFaults::default());
    assert_eq!(c.total(), 0);
    assert_eq!(r.misses.deadline_misses, 0);
    let strip = |v: &[sim::Sample]| v.iter().map(|s| (s.k, s.eta.map(f64::to_bits), s.u.map(f64::to_bits))).collect::<Vec<_>>();
    assert_eq!(strip(&s), strip(&reference));

    // A delay shorter than the lock-step wait only slows the run down.
    let (r, s, c) = closed_loop(parse("delay_command_ms = 2\ndelay_command_rate = 0.2\nseed = 1"));
    assert!(c.delayed_commands > 10);
    assert_eq!(r.misses.deadline_misses, 0);
    assert_eq!(strip(&s), strip(&reference));

    // Dropped commands are the run's deadline misses, held then failsafe as the policy says.
    let f = parse("drop_command_rate = 0.1\nseed = 7");
    let (r, s, c) = closed_loop(f);
    assert!(c.dropped_commands > 5);
    assert_eq!(r.misses.deadline_misses, c.dropped_commands);
    assert_eq!(s.iter().filter(|x| x.missed).count() as u64, c.dropped_commands);
    assert_ne!(strip(&s), strip(&reference));
    // …and deterministically so.
    let (r2, s2, c2) = closed_loop(f);
    assert_eq!((c2, r2.misses.deadline_misses), (c, r.misses.deadline_misses));
    assert_eq!(strip(&s2), strip(&s));
}

// ------------------------------------------------------------ the real CLI

/// `plant-sim hil --json` over `transport`, lock-step, a short Case 1 and `--link-fault` items; (exit code, JSON, CSV).
fn hil(transport: &str, secs: &str, faults: &[&str]) -> (i32, serde_json::Value, Vec<u8>) {
    let tmp = odin_ftc::TempDir::new("link-faults-cli");
    let out = tmp.path().join("run");
    let out_s = out.to_str().expect("a UTF-8 temp path");
    let mut args = vec!["--scenario", "case1", "--duration-s", secs, "--transport", transport, "--json", "--out", out_s];
    for f in faults {
        args.extend(["--link-fault", f]);
    }
    let mut c = odin_ftc::hil(&args);
    let o = c.output().unwrap();
    (o.status.code().unwrap_or(-1), odin_ftc::json_of(&o), std::fs::read(out.join("trajectory.csv")).unwrap_or_default())
}

fn count(j: &serde_json::Value, k: &str) -> u64 {
    j["link_faults"][k].as_u64().unwrap_or_else(|| panic!("link_faults.{k} missing: {j}"))
}

/// Every kind the JSON names, and nothing else counted.
fn only(j: &serde_json::Value, k: &str) -> u64 {
    let lf = j["link_faults"].as_object().expect("link_faults object");
    for (name, v) in lf {
        if name != k {
            assert_eq!(v.as_u64(), Some(0), "{name} counted with only {k} configured: {lf:?}");
        }
    }
    count(j, k)
}

#[test]
fn cli_without_link_faults_counts_nothing() {
    let (rc, j, _) = hil("udp", "2", &[]);
    assert_eq!(rc, 0);
    assert_eq!(j["link_faults"].as_object().unwrap().len(), 13);
    assert!(j["link_faults"].as_object().unwrap().values().all(|v| v.as_u64() == Some(0)), "{j}");
}

#[test]
fn cli_dropped_frames_are_the_runs_deadline_misses() {
    for (key, kind) in [("drop_command_rate=0.1", "dropped_commands"), ("drop_state_rate=0.1", "dropped_states")] {
        let (rc, j, _) = hil("udp", "10", &["seed=3", key]);
        assert_eq!(rc, 0, "{key}: {j}");
        let n = only(&j, kind);
        // 1000 samples at 10 %: the seeded draws give a count near 100, and each is one miss.
        assert!((60..=140).contains(&n), "{key}: {n}");
        assert_eq!(j["deadline_misses"].as_u64(), Some(n), "{key}");
        assert_eq!(j["link_samples"]["held"].as_u64().unwrap() + j["link_samples"]["failsafe"].as_u64().unwrap(), n, "{key}");
    }
}

#[test]
fn cli_duplicated_commands_arrive_as_stale_answers() {
    let (rc, j, csv) = hil("udp", "10", &["seed=3", "duplicate_command_rate=0.2"]);
    assert_eq!(rc, 0);
    let n = only(&j, "duplicated_commands");
    assert!(n > 100, "{n}");
    // Each second copy comes after its sample has been answered: discarded as late, never applied
    // (the last sample's second copy comes after the run has ended).
    let late = j["late_commands"].as_u64().unwrap();
    assert!(late == n || late + 1 == n, "late {late}, duplicated {n}");
    assert_eq!(j["deadline_misses"], 0);
    let (_, _, clean) = hil("udp", "10", &[]);
    assert_eq!(csv, clean, "a duplicate changed what the plant applied");
}

#[test]
fn cli_reordered_commands_miss_their_sample_and_arrive_late() {
    let (rc, j, _) = hil("udp", "10", &["seed=3", "reorder_command_rate=0.1"]);
    assert_eq!(rc, 0);
    let n = only(&j, "reordered_commands");
    assert!(n > 50, "{n}");
    assert_eq!(j["deadline_misses"].as_u64(), Some(n));
    // Each arrives after its successor, late — except one held back at the very end (no successor).
    let late = j["late_commands"].as_u64().unwrap();
    assert!(late == n || late + 1 == n, "late {late}, reordered {n}");
}

#[test]
fn cli_a_freeze_window_hits_exactly_its_samples() {
    let (rc, j, csv) = hil("udp", "5", &["freeze_state_window_s=[1.0, 2.0]"]);
    assert_eq!(rc, 0);
    assert_eq!(only(&j, "frozen_states"), 100);
    let (_, _, clean) = hil("udp", "5", &[]);
    // The same up to t = 1 s (rows 0..=100 with the header), different after.
    let rows = |b: &[u8]| String::from_utf8(b.to_vec()).unwrap().lines().map(str::to_string).collect::<Vec<_>>();
    let (a, b) = (rows(&csv), rows(&clean));
    assert_eq!(a[..101], b[..101]);
    assert_ne!(a[101..], b[101..]);
}

#[test]
fn cli_faults_are_the_same_over_every_transport() {
    let f = ["seed=11", "drop_command_rate=0.05", "corrupt_state_rate=0.05", "delay_command_ms=1", "delay_command_rate=0.1"];
    let (rc_u, ju, cu) = hil("udp", "5", &f);
    let (rc_z, jz, cz) = hil("zenoh", "5", &f);
    assert_eq!((rc_u, rc_z), (0, 0), "{ju}\n{jz}");
    assert_eq!(ju["link_faults"], jz["link_faults"]);
    assert!(count(&ju, "corrupted_states") > 0 && count(&ju, "dropped_commands") > 0 && count(&ju, "delayed_commands") > 0);
    assert_eq!(cu, cz, "the same faults gave different runs over udp and zenoh");
}

#[test]
fn cli_a_nan_command_is_refused_and_its_sample_is_a_miss() {
    let (rc, j, csv) = hil("udp", "10", &["seed=1", "corrupt_command_rate=0.01", "corrupt_command_mode=\"nan\""]);
    let n = only(&j, "corrupted_commands");
    assert!(n >= 1, "{j}");
    // The plant's command check refuses a non-finite thrust (never applied); in lock-step the
    // awaited answer will not come again, so each is one miss, held — not a hung controller (exit 5).
    assert_eq!(rc, 0, "{j}");
    assert_eq!(j["foreign_by_kind"]["non_finite"].as_u64(), Some(n), "{j}");
    assert_eq!(j["deadline_misses"].as_u64(), Some(n), "{j}");
    assert_eq!(j["diverged"], false);
    let text = String::from_utf8(csv).unwrap();
    assert!(!text.contains("NaN") && !text.contains("nan"), "a refused NaN reached the trajectory");
}

#[test]
fn cli_a_bad_link_key_is_named() {
    let o = std::process::Command::new(odin_ftc::plant_sim_bin())
        .args(["hil", "--scenario", "case1", "--transport", "udp", "--link-fault", "drop_command_rate=1.5"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(6));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("`link.drop_command_rate`") && e.contains("--link-fault drop_command_rate=1.5"), "{e}");
}

#[test]
fn cli_dropping_the_last_command_is_a_miss_on_every_transport() {
    // Measured (issue 20): dropping only the last command ended UDP
    // lock-step with exit 4 "controller died" and 499 of 500 rows in 2 of 6
    // tries, while iceoryx2 always gave exit 0 and 500 rows.
    let mut csvs = Vec::new();
    for t in ["udp", "udp", "udp", "iceoryx2", "uds"] {
        let (rc, j, csv) = hil(t, "1", &["drop_command_window_s=[0.985,1.0]"]);
        assert_eq!(rc, 0, "{t}: {j}");
        assert_eq!(j["samples"].as_u64(), Some(100), "{t}: {j}");
        assert_eq!(count(&j, "dropped_commands"), 1, "{t}: {j}");
        assert_eq!(j["deadline_misses"].as_u64(), Some(1), "{t}: {j}");
        csvs.push(csv);
    }
    assert!(csvs.windows(2).all(|w| w[0] == w[1]), "one seed, one CSV, whatever the transport");
}

#[test]
fn cli_every_command_dropped_exceeds_max_misses_with_exit_8() {
    let tmp = odin_ftc::TempDir::new("link-faults-max");
    let out = odin_ftc::hil(&[
        "--scenario",
        "case1",
        "--duration-s",
        "0.5",
        "--transport",
        "udp",
        "--json",
        "--max-misses",
        "10",
        "--link-fault",
        "drop_command_rate=1.0",
    ])
    .current_dir(tmp.path())
    .output()
    .unwrap();
    let j = odin_ftc::json_of(&out);
    assert_eq!(out.status.code(), Some(8), "{j}");
    assert_eq!(j["deadline_misses"].as_u64(), Some(50), "{j}");
}

#[test]
fn cli_an_injected_outage_in_real_time_is_misses_not_a_hung_controller() {
    // Measured: an outage ≥ --peer-timeout-ms in real time ended as "hung" (exit 5).
    let tmp = odin_ftc::TempDir::new("link-faults-outage");
    let out = odin_ftc::hil(&[
        "--scenario",
        "case1",
        "--duration-s",
        "1.5",
        "--transport",
        "udp",
        "--mode",
        "realtime",
        "--peer-timeout-ms",
        "200",
        "--json",
        "--link-fault",
        "drop_command_window_s=[0.5,1.0]",
    ])
    .current_dir(tmp.path())
    .output()
    .unwrap();
    let j = odin_ftc::json_of(&out);
    assert_eq!(out.status.code(), Some(0), "{j}");
    assert_eq!(j["completed"], true, "{j}");
    assert!(j["deadline_misses"].as_u64().unwrap() >= 45, "{j}");
}

#[test]
fn a_controller_claiming_the_plants_failsafe_bit_is_refused_and_counted() {
    // Measured (issue 20): a controller setting bit 64 (LINK_FAILSAFE, "set
    // only by the plant") while sending full thrust got zero_thrust_samples
    // 200/200 with a trajectory identical to the normal run.
    let sc = odin_ftc::short_scenario(1.0, "");
    let (plant, mut ctl) = loopback::pair();
    let server = std::thread::spawn(move || {
        let cfg = ctl.recv_config_until(now_ns() + 5_000 * MS).unwrap().expect("a configuration");
        let c = Config::<f64>::from_frame(&cfg).unwrap();
        ctl.send_ack(&ConfigAck::answer(&cfg, true, std::process::id() as u64, cfg.precision, cfg.wait, "", "")).unwrap();
        let mut ctrl = Controller::new(c).unwrap();
        while let Ok(Some(st)) = ctl.recv_state_until(now_ns() + 10_000 * MS) {
            let mut cmd = controller::respond(&mut ctrl, &st);
            cmd.status |= status::LINK_FAILSAFE;
            if ctl.send_command(&cmd).is_err() {
                break;
            }
        }
    });
    let opt = Options { mode: Mode::Lockstep, period_ns: 10 * MS, deadline_ns: 5 * MS, peer_timeout_ns: 5_000 * MS, spin_ns: 0 };
    let frame = sc.controller_config().to_frame(1);
    let mut link = Remote::start(FaultyPort::new(plant, LinkFaults::default()), opt, frame, None, Duration::from_secs(5), sc.samples() as usize).unwrap();
    let mut hooks = Collect::default();
    let r = sim::run(&sc, &mut link, &mut hooks, MissPolicy::default(), &now_ns).unwrap();
    let refused = link.rejected.of(shared::guard::Reject::Status);
    link.finish(Duration::ZERO);
    drop(link);
    server.join().unwrap();
    assert_eq!(refused, 100, "every command claiming the plant's bit is refused");
    // Nothing the controller sent was applied: every sample is held or failsafe.
    assert!(hooks.0.iter().all(|s| s.link != sim::LinkState::Fresh), "a refused command was applied");
    // zero_thrust_samples counts what was applied: the plant's own failsafe
    // (zero thrust), not the bit the controller claimed on full thrust.
    let failsafe: Vec<_> = hooks.0.iter().filter(|s| s.link == sim::LinkState::Failsafe).collect();
    assert!(failsafe.iter().all(|s| s.u.iter().all(|&u| u == 0.0)));
    assert_eq!(r.metrics.zero_thrust_samples, failsafe.len() as u64, "zero_thrust_samples counts what was applied");
    assert!(failsafe.len() < 100, "the first misses are held, then the failsafe");
}
