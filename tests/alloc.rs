//! No allocation on the measured path (issue 5).
//!
//! A counting global allocator (per thread, so the parallel tests of this
//! file do not see each other's allocations) shows that
//!
//! - the controller step — [`Controller::step`] and [`controller::respond`],
//!   every method, f64 and f32, on a closed-loop trajectory through the
//!   Case 1 fault, and on the invalid-input and singular-pitch paths —
//!   allocates nothing;
//! - the UDP and Unix-socket baselines (send, receive, frame encode/decode)
//!   allocate nothing;
//! - and it measures what iceoryx2 0.10 allocates per sample, call by call
//!   (`loan_uninit`, `write_payload`+`send`, `notify`, `receive`, sample
//!   drop, `Listener::try_wait`, `WaitSet::wait_and_process_once`) and
//!   through the project's `Endpoint`. The figures are printed
//!   (`cargo test --release --test alloc -- --nocapture`) and pinned, so
//!   that `docs/timing.md` stays true when iceoryx2 is upgraded.

use controller::{respond, Controller, Method, StepInput};
use shared::frame::{CommandFrame, StateFrame, COMMAND_BYTES, STATE_BYTES};
use shared::Real;
use sim::scenario::Scenario;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
    static BYTES: Cell<u64> = const { Cell::new(0) };
}

fn bump(n: usize) {
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
    let _ = BYTES.try_with(|c| c.set(c.get() + n as u64));
}

// SAFETY: every call is forwarded to the system allocator unchanged; the
// counters are const-initialised thread locals without destructors, so
// touching them never allocates or recurses.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        bump(l.size());
        unsafe { System.alloc(l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        bump(l.size());
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        bump(n);
        unsafe { System.realloc(p, l, n) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations (count, bytes) made by this thread while running `f`.
fn counted<R>(f: impl FnOnce() -> R) -> (R, u64, u64) {
    let (a0, b0) = (ALLOCS.with(Cell::get), BYTES.with(Cell::get));
    let r = f();
    (r, ALLOCS.with(Cell::get) - a0, BYTES.with(Cell::get) - b0)
}

/// Closed loop through the Case 1 fault (at 20 s) with the controller at
/// precision `T`, counting allocations inside `respond` (and thus
/// `Controller::step`) only.
fn closed_loop_allocs<T: Real>(m: Method, samples: u64) -> (u64, u64) {
    let sc = Scenario::load("case1").unwrap().with_method(m);
    let mut ctrl = Controller::<T>::new(sc.controller_config().cast::<T>()).unwrap();
    let mut plant = sim::build_plant(&sc);
    let (mut n, mut bytes) = (0, 0);
    for k in 0..samples {
        let st = StateFrame::new(k, plant.eta.into(), plant.nu.into());
        let (cmd, a, b) = counted(|| respond(&mut ctrl, &st));
        n += a;
        bytes += b;
        for _ in 0..sc.substeps() {
            plant.step(&cmd.u);
        }
    }
    (n, bytes)
}

#[test]
fn controller_respond_allocates_nothing_every_method_both_precisions() {
    // 2 500 samples = 25 s: the abrupt fault at 20 s and the PAM ramp are inside.
    for m in Method::ALL {
        let (a, b) = closed_loop_allocs::<f64>(m, 2500);
        assert_eq!((a, b), (0, 0), "{} f64: respond allocated {a} times ({b} bytes)", m.id());
        let (a, b) = closed_loop_allocs::<f32>(m, 2500);
        assert_eq!((a, b), (0, 0), "{} f32: respond allocated {a} times ({b} bytes)", m.id());
    }
}

#[test]
fn controller_step_allocates_nothing_on_the_error_paths() {
    let sc = Scenario::load("case1").unwrap();
    let mut ctrl = Controller::<f64>::new(sc.controller_config()).unwrap();
    let ok = StepInput { k: 0, eta: [1.0, 1.0, -1.0, 0.1, 0.1, 0.7], nu: [0.2; 6] };
    let nan = StepInput { k: 1, eta: [f64::NAN, 1.0, -1.0, 0.1, 0.1, 0.7], nu: [0.2; 6] };
    let singular = StepInput { k: 2, eta: [1.0, 1.0, -1.0, 0.1, core::f64::consts::FRAC_PI_2, 0.7], nu: [0.2; 6] };
    let huge = StepInput { k: 3, eta: [1e300; 6], nu: [1e300; 6] };
    for inp in [ok, nan, singular, huge, ok] {
        let (out, a, b) = counted(|| ctrl.step(&inp));
        assert_eq!((a, b), (0, 0), "step at k={} (status {:#x}) allocated", inp.k, out.status);
    }
    let mut bad = StateFrame::new(4, [0.0; 6], [0.0; 6]);
    bad.version = 999;
    let (cmd, a, _) = counted(|| respond(&mut ctrl, &bad));
    assert_ne!(cmd.status, 0);
    assert_eq!(a, 0, "respond to a frame of another version allocated");
}

#[test]
fn socket_baselines_allocate_nothing_per_sample() {
    use link::ipc::Wait;
    use link::sock::{Dgram, Kind};
    for kind in [Kind::Udp, Kind::Uds] {
        let addr = match kind {
            Kind::Udp => "127.0.0.1:0".to_string(),
            Kind::Uds => format!("@odin-ftc/alloc-test-{}/plant", std::process::id()),
        };
        let (plant, addr) = Dgram::bind(kind, &addr).unwrap();
        let ctrl = Dgram::connect_to(kind, &addr).unwrap();
        ctrl.send(&link::sock::HELLO).unwrap();
        let mut buf = [0u8; 2048];
        let deadline = link::rt::now_ns() + 1_000_000_000;
        let (_, from) = loop {
            if let Some(x) = plant.recv_from_peer(&mut buf).unwrap() {
                break x;
            }
            assert!(link::rt::now_ns() < deadline, "no hello");
        };
        plant.connect_peer(&from).unwrap();
        let mut total = 0;
        for k in 0..1000u64 {
            let ((), a, _) = counted(|| {
                let st = StateFrame::new(k, [1.0; 6], [0.5; 6]);
                plant.send(&st.to_bytes()).unwrap();
                let n = ctrl.recv_until(&mut buf, link::rt::now_ns() + 1_000_000_000, Wait::Event).unwrap().unwrap();
                assert_eq!(n, STATE_BYTES);
                let st = StateFrame::from_bytes(buf[..STATE_BYTES].try_into().unwrap());
                let cmd = CommandFrame { seq: st.seq, state_sent_ns: st.sent_ns, ..Default::default() };
                ctrl.send(&cmd.to_bytes()).unwrap();
                let n = plant.recv_until(&mut buf, link::rt::now_ns() + 1_000_000_000, Wait::Busy).unwrap().unwrap();
                assert_eq!(n, COMMAND_BYTES);
                assert_eq!(CommandFrame::from_bytes(buf[..COMMAND_BYTES].try_into().unwrap()).seq, k);
            });
            total += a;
        }
        assert_eq!(total, 0, "{}: {total} allocations in 1000 exchanges", kind.id());
    }
}

/// Set in the child process [`iceoryx2_allocations_per_sample`] runs in.
const ALLOC_CHILD: &str = "ODIN_FTC_ALLOC_TEST_CHILD";

/// What iceoryx2 itself allocates per sample, call by call.
///
/// It runs in a child process whose private root (`ODIN_FTC_ROOT`) does not
/// exist yet, as on a fresh machine, and then checks the root is 0700. This
/// test used to make its node with `link::ipc::config()` alone: iceoryx2
/// then created the root itself, mode 0750, and every run of the suite
/// after it refused the root ("mode 0750 gives group/others access").
#[test]
fn iceoryx2_allocations_per_sample() {
    use iceoryx2::prelude::*;
    use std::os::unix::fs::PermissionsExt;
    if std::env::var_os(ALLOC_CHILD).is_none() {
        // A short path: iceoryx2's event sockets live under it (a Unix socket path has 108 bytes).
        struct Gone(std::path::PathBuf);
        impl Drop for Gone {
            fn drop(&mut self) {
                let _ = std::fs::remove_dir_all(&self.0);
            }
        }
        let root = std::env::temp_dir().join(format!("oftc-alloc-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let _gone = Gone(root.clone());
        let child = std::process::Command::new(std::env::current_exe().unwrap())
            .args(["--exact", "iceoryx2_allocations_per_sample", "--nocapture", "--test-threads=1"])
            .env(ALLOC_CHILD, "1")
            .env("ODIN_FTC_ROOT", &root)
            .env_remove("ODIN_FTC_IOX_ROOT")
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let (o, _) = odin_ftc::wait_with_timeout(child, std::time::Duration::from_secs(300));
        let err = String::from_utf8_lossy(&o.stderr);
        eprint!("{err}");
        assert!(o.status.success(), "the measurement failed in its child process: {}", String::from_utf8_lossy(&o.stdout));
        for d in [root.clone(), root.join("iceoryx2")] {
            let mode = std::fs::metadata(&d).unwrap_or_else(|e| panic!("{}: {e}", d.display())).permissions().mode() & 0o777;
            assert_eq!(mode, 0o700, "{}: mode {mode:04o} after the test's iceoryx2 nodes; every run would refuse it", d.display());
        }
        return;
    }
    link::ipc::quiet_logs();
    let cfg = link::ipc::secure_config().unwrap();
    let run = format!("alloc-{}", link::ipc::new_run_id());
    let node = NodeBuilder::new().config(&cfg).signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>().unwrap();
    let name: ServiceName = format!("odin-ftc/{run}/state").as_str().try_into().unwrap();
    let svc = node.service_builder(&name).publish_subscribe::<StateFrame>().subscriber_max_buffer_size(4).enable_safe_overflow(true).open_or_create().unwrap();
    let publisher = svc.publisher_builder().create().unwrap();
    let subscriber = svc.subscriber_builder().create().unwrap();
    let ev_name: ServiceName = format!("odin-ftc/{run}/state.ev").as_str().try_into().unwrap();
    let ev = node.service_builder(&ev_name).event().open_or_create().unwrap();
    let notifier = ev.notifier_builder().create().unwrap();
    let listener = ev.listener_builder().create().unwrap();
    let waitset = WaitSetBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>().unwrap();
    let _guard = waitset.attach_notification(&listener).unwrap();

    const N: u64 = 1000;
    let mut c = [0u64; 7];
    let mut loan_bytes = 0u64;
    for k in 0..N + 100 {
        let st = StateFrame::new(k, [1.0; 6], [0.5; 6]);
        let (s, a0, b0) = counted(|| publisher.loan_uninit().unwrap());
        let ((), a1, _) = counted(|| {
            s.write_payload(st).send().unwrap();
        });
        let (_, a2, _) = counted(|| notifier.notify().unwrap());
        let (sample, a3, _) = counted(|| subscriber.receive().unwrap().expect("a sample"));
        assert_eq!(sample.seq, k);
        let ((), a4, _) = counted(|| drop(sample));
        let (_, a5, _) = counted(|| listener.try_wait(|_| {}).unwrap());
        // WaitSet path (not used by the project's loops, which ppoll the listener's fd).
        notifier.notify().unwrap();
        let (_, a6, _) = counted(|| {
            waitset
                .wait_and_process_once(|_| {
                    listener.try_wait(|_| {}).unwrap();
                    CallbackProgression::Continue
                })
                .unwrap()
        });
        if k >= 100 {
            loan_bytes += b0;
            for (t, a) in c.iter_mut().zip([a0, a1, a2, a3, a4, a5, a6]) {
                *t += a;
            }
        }
    }
    let per = |x: u64| x as f64 / N as f64;
    let names = ["loan_uninit", "write_payload+send", "notify", "receive", "drop(sample)", "Listener::try_wait", "WaitSet::wait_and_process_once (1 event)"];
    eprintln!("iceoryx2 0.10 allocations per call (mean of {N}, after 100 warm-up):");
    for (n, x) in names.iter().zip(c) {
        eprintln!("  {n:<44} {:.2}", per(x));
    }
    eprintln!("  (each loan allocates {:.0} bytes)", per(loan_bytes));

    // The same through the project's Endpoint (what `hil` and `jitter` call per sample).
    use link::ipc::{ControllerEndpoint, PlantEndpoint, Role, Wait};
    let mut ep = [0u64; 4];
    for wait in [Wait::Busy, Wait::Event] {
        let run = format!("alloc-ep-{}-{}", wait.id(), link::ipc::new_run_id());
        let plant = PlantEndpoint::open(&cfg, &run, Role::Plant, wait).unwrap();
        let ctrl = ControllerEndpoint::open(&cfg, &run, Role::Controller, wait).unwrap();
        let mut t = [0u64; 4];
        // Issue 13: sealed and checked as the ports do (the seal allocates nothing either).
        let key = shared::auth::Key([7; 16]);
        let ok = |f: &_, s: &_| key.open_frame(Some(1), f, s).is_ok();
        let ok_c = |f: &_, s: &_| key.open_frame(Some(1), f, s).is_ok();
        for k in 0..N + 100 {
            let st = StateFrame::new(k, [1.0; 6], [0.5; 6]);
            let (_, a0, _) = counted(|| plant.send(st, key.seal_frame(1, &st)).unwrap());
            let (got, a1, _) = counted(|| ctrl.recv_until(link::rt::now_ns() + 1_000_000_000, std::time::Duration::from_millis(50), ok).unwrap().unwrap());
            assert_eq!(got.seq, k);
            let cmd = CommandFrame { seq: k, ..Default::default() };
            let (_, a2, _) = counted(|| ctrl.send(cmd, key.seal_frame(1, &cmd)).unwrap());
            let (got, a3, _) = counted(|| plant.recv_until(link::rt::now_ns() + 1_000_000_000, std::time::Duration::from_millis(50), ok_c).unwrap().unwrap());
            assert_eq!(got.seq, k);
            if k >= 100 {
                for (x, a) in t.iter_mut().zip([a0, a1, a2, a3]) {
                    *x += a;
                }
            }
        }
        eprintln!(
            "  Endpoint ({:<5}) send {:.2}, recv_until {:.2} per sample (state and command alike: {:.2} / {:.2})",
            wait.id(),
            per(t[0]),
            per(t[1]),
            per(t[2]),
            per(t[3])
        );
        if wait == Wait::Event {
            ep = t;
        }
    }

    // Pinned (iceoryx2 0.10.0, Cargo.lock): one allocation per loan, none
    // elsewhere on the project's path; two per WaitSet wake-up. If this
    // fails after an upgrade, update docs/timing.md with the printed figures.
    assert_eq!(c[0], N, "loan_uninit: expected 1 allocation per call");
    assert_eq!(&c[1..6], &[0, 0, 0, 0, 0], "send/notify/receive/drop/try_wait: expected none");
    assert_eq!(c[6], 2 * N, "WaitSet::wait_and_process_once: expected 2 allocations per wake-up");
    assert_eq!(ep, [N, 0, N, 0], "Endpoint: expected one allocation per send (the loan), none per receive");
}
