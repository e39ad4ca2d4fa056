//! Issue 20 item 2, "services checked": a process that creates a run's
//! iceoryx2 services before the plant — with room for a second port, other
//! buffers, other types, or exactly the run's configuration — never carries
//! the run. The plant (which creates every service of its run) refuses a
//! service that exists already, naming it and the attribute that differs;
//! the controller (which opens them) checks each one's static configuration
//! and refuses a mismatch the same way. Both exit 13 (`SERVICE_MISMATCH`).
//!
//! The rogue is this test process: a real iceoryx2 node with the project's
//! configuration (prefix, private root), alive while the real `plant-sim
//! hil --transport iceoryx2` / `controller run` processes start.

use core::fmt::Debug;
use iceoryx2::prelude::*;
use odin_ftc::{controller_bin, hil, TempDir};
use shared::auth::Seal;
use shared::frame::{CommandFrame, ConfigAck, ConfigFrame, StateFrame};
use std::process::{Command, Stdio};

const SERVICE_MISMATCH: i32 = 13;

/// One way a rogue's service differs from the run's.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Twist {
    /// Exactly the run's configuration.
    None,
    Publishers,
    Subscribers,
    Nodes,
    Buffer,
    History,
    Borrowed,
    NoSafeOverflow,
    PayloadType,
    NoUserHeader,
    Notifiers,
    Listeners,
    EventNodes,
    MaxEventId,
    Deadline,
    DeadEvent,
}

impl Twist {
    /// The attribute a refusal names.
    fn attribute(self) -> &'static str {
        match self {
            Twist::None => "exists before this plant created it",
            Twist::Publishers => "max_publishers",
            Twist::Subscribers => "max_subscribers",
            Twist::Nodes | Twist::EventNodes => "max_nodes",
            Twist::Buffer => "subscriber_max_buffer_size",
            Twist::History => "history_size",
            Twist::Borrowed => "subscriber_max_borrowed_samples",
            Twist::NoSafeOverflow => "safe_overflow",
            Twist::PayloadType | Twist::NoUserHeader => "type",
            Twist::Notifiers => "max_notifiers",
            Twist::Listeners => "max_listeners",
            Twist::MaxEventId => "event_id_max_value",
            Twist::Deadline => "deadline",
            Twist::DeadEvent => "notifier_dead_event",
        }
    }
}

type Ps<T, H> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, H>;
type Ev = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

/// What the rogue holds (its services live as long as this).
#[allow(dead_code)]
enum Made {
    Ps(Box<dyn Debug>),
    Ev(Ev),
}

fn name(run: &str, leaf: &str) -> ServiceName {
    format!("odin-ftc/{run}/{leaf}").as_str().try_into().unwrap()
}

/// The run's own QoS for a pub/sub leaf, with `t` applied when `twisted`.
fn pubsub<T: Debug + ZeroCopySend + 'static, H: Debug + ZeroCopySend + Default + 'static>(
    node: &Node<ipc::Service>,
    run: &str,
    leaf: &str,
    history: usize,
    t: Twist,
) -> Ps<T, H> {
    let buffer = if history > 0 { 1 } else { 4 };
    let b = node
        .service_builder(&name(run, leaf))
        .publish_subscribe::<T>()
        .user_header::<H>()
        .max_publishers(if t == Twist::Publishers { 2 } else { 1 })
        .max_subscribers(if t == Twist::Subscribers { 2 } else { 1 })
        .max_nodes(if t == Twist::Nodes { 8 } else { 4 })
        .enable_safe_overflow(t != Twist::NoSafeOverflow)
        .subscriber_max_buffer_size(if t == Twist::Buffer { 8 } else { buffer })
        .history_size(if t == Twist::History { history + 1 } else { history });
    let b = if t == Twist::Borrowed { b.subscriber_max_borrowed_samples(5) } else { b };
    b.create().unwrap_or_else(|e| panic!("rogue: creating {leaf}: {e:?}"))
}

fn event(node: &Node<ipc::Service>, run: &str, leaf: &str, t: Twist) -> Ev {
    let b = node
        .service_builder(&name(run, &format!("{leaf}.ev")))
        .event()
        .max_notifiers(if t == Twist::Notifiers { 2 } else { 1 })
        .max_listeners(if t == Twist::Listeners { 2 } else { 1 })
        .max_nodes(if t == Twist::EventNodes { 8 } else { 4 });
    let b = match t {
        Twist::MaxEventId => b.event_id_max_value(1024),
        Twist::Deadline => b.deadline(core::time::Duration::from_secs(1)),
        Twist::DeadEvent => b.notifier_dead_event(EventId::new(7)),
        _ => b,
    };
    b.create().unwrap_or_else(|e| panic!("rogue: creating {leaf}.ev: {e:?}"))
}

/// Creates the services of `run`, `twisted` on the one named `on` (the
/// others as the run makes them; `only`: just that one).
fn rogue(node: &Node<ipc::Service>, run: &str, t: Twist, on: &str, only: bool) -> Vec<Made> {
    let mut v = Vec::new();
    let tw = |leaf: &str| if leaf == on { t } else { Twist::None };
    let want = |leaf: &str| !only || leaf == on;
    for leaf in ["state", "command"] {
        if want(leaf) {
            let made: Box<dyn Debug> = match (leaf, tw(leaf)) {
                (_, Twist::PayloadType) => Box::new(pubsub::<u64, Seal>(node, run, leaf, 0, Twist::None)),
                ("state", Twist::NoUserHeader) => Box::new(pubsub::<StateFrame, ()>(node, run, leaf, 0, Twist::None)),
                ("state", x) => Box::new(pubsub::<StateFrame, Seal>(node, run, leaf, 0, x)),
                (_, Twist::NoUserHeader) => Box::new(pubsub::<CommandFrame, ()>(node, run, leaf, 0, Twist::None)),
                (_, x) => Box::new(pubsub::<CommandFrame, Seal>(node, run, leaf, 0, x)),
            };
            v.push(Made::Ps(made));
        }
    }
    if want("config") {
        v.push(Made::Ps(Box::new(pubsub::<ConfigFrame, Seal>(node, run, "config", 1, tw("config")))));
    }
    if want("ack") {
        v.push(Made::Ps(Box::new(pubsub::<ConfigAck, Seal>(node, run, "ack", 1, tw("ack")))));
    }
    for leaf in ["state", "command"] {
        let ev = format!("{leaf}.ev");
        if want(&ev) {
            v.push(Made::Ev(event(node, run, leaf, if on == ev { t } else { Twist::None })));
        }
    }
    v
}

fn rogue_node() -> Node<ipc::Service> {
    link::ipc::quiet_logs();
    let cfg = link::ipc::secure_config().unwrap();
    NodeBuilder::new().config(&cfg).signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>().unwrap()
}

fn run_id(tag: &str) -> String {
    format!("svc-{tag}-{}", link::ipc::new_run_id())
}

/// The cases: the twist, and the service it is applied to (the plant
/// creates state, command, config, ack, state.ev, command.ev in that order;
/// the controller opens command, state, ack, config, command.ev, state.ev).
const CASES: [(Twist, &str); 16] = [
    (Twist::None, "state"),
    (Twist::Publishers, "state"),
    (Twist::Subscribers, "command"),
    (Twist::Nodes, "config"),
    (Twist::Buffer, "state"),
    (Twist::History, "command"),
    (Twist::Borrowed, "command"),
    (Twist::NoSafeOverflow, "state"),
    (Twist::PayloadType, "state"),
    (Twist::NoUserHeader, "command"),
    (Twist::Notifiers, "state.ev"),
    (Twist::Listeners, "command.ev"),
    (Twist::EventNodes, "state.ev"),
    (Twist::MaxEventId, "command.ev"),
    (Twist::Deadline, "state.ev"),
    (Twist::DeadEvent, "command.ev"),
];

/// The measurement: a rogue makes the run's services first with
/// room for a second port (or any other difference, or none at all); the
/// plant of `hil --transport iceoryx2 --run-id` refuses with exit 13,
/// naming the service and the attribute, and never runs.
#[test]
fn the_plant_refuses_services_made_before_it() {
    let d = TempDir::new("svc-plant");
    let node = rogue_node();
    let mut failed = Vec::new();
    for (t, on) in CASES {
        let run = run_id("p");
        // The plant stops at the first service that exists: the rogue makes only the twisted one
        // (all six for the untwisted case, as the rogue did).
        let held = rogue(&node, &run, t, on, t != Twist::None);
        let out = hil(&["--scenario", "case1", "--duration-s", "0.2", "--transport", "iceoryx2", "--run-id", &run, "--out", d.join(&run).to_str().unwrap()])
            .output()
            .unwrap();
        drop(held);
        let err = String::from_utf8_lossy(&out.stderr);
        let service = format!("odin-ftc/{run}/{on}");
        eprintln!("{t:?} on {on}: exit {:?}: {}", out.status.code(), err.trim());
        if out.status.code() != Some(SERVICE_MISMATCH) || !err.contains(&format!("`{service}`")) || !err.contains(t.attribute()) {
            failed.push(format!("{t:?} on {on}: exit {:?}, stderr: {}", out.status.code(), err.trim()));
        }
        assert!(!d.join(&run).join("trajectory.csv").exists(), "{t:?}: a run was carried by a pre-created service");
    }
    assert!(failed.is_empty(), "not refused as a service mismatch naming the service and the attribute:\n{}", failed.join("\n"));
}

/// The controller's side: `controller run --run-id` opens services a rogue
/// made with other limits (all six, one twisted) and refuses the mismatch
/// with exit 13, naming the service and the attribute.
#[test]
fn the_controller_refuses_services_of_another_configuration() {
    let d = TempDir::new("svc-ctrl");
    let key = d.join("run.key");
    {
        use std::io::Write;
        use std::os::unix::fs::OpenOptionsExt;
        let mut b = [0u8; 16];
        std::fs::File::open("/dev/urandom").and_then(|mut f| std::io::Read::read_exact(&mut f, &mut b)).unwrap();
        let hex: String = b.iter().map(|x| format!("{x:02x}")).collect();
        let mut f = std::fs::OpenOptions::new().write(true).create_new(true).mode(0o600).open(&key).unwrap();
        writeln!(f, "{hex}").unwrap();
    }
    let node = rogue_node();
    let mut failed = Vec::new();
    for (t, on) in CASES.into_iter().filter(|(t, _)| *t != Twist::None) {
        let run = run_id("c");
        let held = rogue(&node, &run, t, on, false);
        let child = Command::new(controller_bin())
            .args(["run", "--transport", "iceoryx2", "--run-id", &run, "--key-file", key.to_str().unwrap(), "--config-timeout-ms", "2000"])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let (out, _) = odin_ftc::wait_with_timeout(child, std::time::Duration::from_secs(30));
        drop(held);
        let err = String::from_utf8_lossy(&out.stderr);
        eprintln!("{t:?} on {on}: exit {:?}: {}", out.status.code(), err.trim());
        let service = format!("odin-ftc/{run}/{on}");
        if out.status.code() != Some(SERVICE_MISMATCH) || !err.contains(&format!("`{service}`")) || !err.contains(t.attribute()) {
            failed.push(format!("{t:?} on {on}: exit {:?}, stderr: {}", out.status.code(), err.trim()));
        }
    }
    assert!(failed.is_empty(), "not refused as a service mismatch naming the service and the attribute:\n{}", failed.join("\n"));
}
