//! The iceoryx2 services of one run, shared by the plant and the controller
//! process (feature `ipc`, host only).
//!
//! ## Isolation
//! Every resource lives under the project's own per-user prefix
//! (`odinftc_<uid>_`) and private root ([`config`], `crate::root`), and every service name carries a run id
//! (`odin-ftc/<run>/state`, …), so several runs on one machine — and the
//! test suite's parallel tests — never see each other's services, and the
//! project's files are recognisable in `/dev/shm`.
//!
//! ## Services of a run
//! | service | payload | direction | QoS |
//! |---|---|---|---|
//! | `odin-ftc/<run>/config` | [`ConfigFrame`] | plant → controller | history 1 (a late controller still gets it) |
//! | `odin-ftc/<run>/ack` | [`ConfigAck`] | controller → plant | history 1 |
//! | `odin-ftc/<run>/state` (+ `.ev` event) | [`StateFrame`] | plant → controller | buffer 4, safe overflow |
//! | `odin-ftc/<run>/command` (+ `.ev` event) | [`CommandFrame`] | controller → plant | buffer 4, safe overflow |
//!
//! ## Crashes
//! iceoryx2 has no daemon: a killed process leaves its node and shared
//! memory behind until another process cleans them. [`clean_stale`] does so
//! at start and says what it removed; [`peer`] tells a dead peer (its node's
//! liveness lock is gone) from a slow or stopped one.
#![allow(unsafe_code)]

use core::fmt::Debug;
use core::time::Duration;
use iceoryx2::config::Config;
use iceoryx2::node::NodeView;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shared::auth::{Seal, WireFrame};
use shared::frame::{CommandFrame, ConfigAck, ConfigFrame, StateFrame};

use crate::OpenError;

/// An IPC failure (iceoryx2's error, rendered).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IpcError(pub String);

impl core::fmt::Display for IpcError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for IpcError {}

fn e<E: Debug>(what: &str) -> impl Fn(E) -> IpcError + '_ {
    move |x| IpcError(format!("{what}: {x:?}"))
}

/// The project's iceoryx2 configuration (prefix, root). Every process and
/// every node listing must use the same one.
///
/// This only describes the configuration; it checks nothing. A node made
/// with it on a machine where the private root does not exist yet makes
/// iceoryx2 create the root itself, mode 0750, and every run after that
/// refuses it (group access). Whatever creates a node or lists nodes takes
/// [`secure_config`] instead.
pub fn config() -> Config {
    let mut c = Config::default();
    // Issue 13: a per-user prefix (`odinftc_<uid>_`) and the private root
    // (`shared::root`), unless ODIN_FTC_IOX_ROOT names another root.
    c.global.prefix = FileName::new(crate::root::iox_prefix().as_bytes()).expect("valid prefix");
    let root = std::env::var("ODIN_FTC_IOX_ROOT").unwrap_or_else(|_| crate::root::default_path().join("iceoryx2").to_string_lossy().into_owned());
    let root = if root.ends_with('/') { root } else { root + "/" };
    c.global.set_root_path(&Path::new(root.as_bytes()).expect("valid root path"));
    c
}

/// Issue 13: checks (creating it 0700 if absent) the private root and its
/// `iceoryx2/` directory, before any node is created; refused when a
/// symlink, foreign or open to others. Then the `/dev/shm` segments of this
/// user's prefix ([`crate::root::secure_shm`]); the ports call it again
/// once their node exists (iceoryx2 creates its global management segment
/// 0666 with the first node).
pub fn secure_root() -> Result<(), IpcError> {
    let root = crate::root::Root::open_default().map_err(|e| IpcError(format!("private root: {e}")))?;
    match std::env::var_os("ODIN_FTC_IOX_ROOT") {
        None => {
            root.iceoryx2().map_err(|e| IpcError(format!("private root: {e}")))?;
        }
        // Another root, checked the same way (created 0700 if absent).
        Some(p) => crate::root::ensure_private_dir(std::path::Path::new(&p)).map_err(|e| IpcError(format!("ODIN_FTC_IOX_ROOT: {e}")))?,
    }
    crate::root::secure_shm(std::path::Path::new(crate::root::SHM_DIR), &crate::root::iox_prefix()).map_err(|e| IpcError(format!("shared memory: {e}")))?;
    Ok(())
}

/// [`secure_root`], then [`config`]: the configuration to create or list
/// nodes with. The private root exists (0700) before iceoryx2 sees it.
pub fn secure_config() -> Result<Config, IpcError> {
    secure_root()?;
    Ok(config())
}

/// Silences iceoryx2's own logging below errors (it would print on every cleanup).
pub fn quiet_logs() {
    set_log_level(LogLevel::Error);
}

/// A fresh run id: unique per process and start time.
pub fn new_run_id() -> String {
    format!("r{}-{:x}", std::process::id(), crate::rt::now_ns() & 0xffff_ffff_ffff)
}

/// Which side of the loop a process is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// The plant simulator.
    Plant,
    /// The controller.
    Controller,
}

impl Role {
    fn id(self) -> &'static str {
        match self {
            Role::Plant => "plant",
            Role::Controller => "controller",
        }
    }
}

/// The node name of a role in a run.
pub fn node_name(run: &str, role: Role) -> String {
    format!("odin-ftc/{run}/{}", role.id())
}

/// What [`clean_stale`] found.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct StaleReport {
    /// Dead nodes found: (node name, pid).
    pub dead: Vec<(String, u32)>,
    /// Of those, how many had their resources removed.
    pub cleaned: usize,
}

impl core::fmt::Display for StaleReport {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        if self.dead.is_empty() {
            return write!(f, "ipc: no stale resources from earlier runs");
        }
        write!(f, "ipc: cleaned {} of {} stale node(s) left by crashed runs:", self.cleaned, self.dead.len())?;
        for (n, p) in &self.dead {
            write!(f, " {n} (pid {p})")?;
        }
        Ok(())
    }
}

/// Removes the resources of every dead node of this project (any run).
pub fn clean_stale(cfg: &Config) -> Result<StaleReport, IpcError> {
    let mut rep = StaleReport::default();
    Node::<ipc::Service>::list(cfg, |s| {
        if let NodeState::Dead(v) = s {
            let (name, pid) = match v.details() {
                Some(d) => (d.name().as_str().to_string(), d.process_id().value() as u32),
                None => ("<unnamed>".to_string(), 0),
            };
            rep.dead.push((name, pid));
            if v.try_remove_stale_resources().is_ok() {
                rep.cleaned += 1;
            }
        }
        CallbackProgression::Continue
    })
    .map_err(e("listing nodes"))?;
    Ok(rep)
}

/// Liveness of a named peer node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Peer {
    /// Its process holds its liveness lock (it may still be stopped or slow).
    Alive(u32),
    /// Its process is gone without cleaning up (killed, crashed).
    Dead(u32),
    /// No such node (never started, exited cleanly, or already cleaned).
    Absent,
}

/// Looks a node up by name.
pub fn peer(cfg: &Config, name: &str) -> Peer {
    let mut out = Peer::Absent;
    let _ = Node::<ipc::Service>::list(cfg, |s| {
        let (n, pid, dead) = match &s {
            NodeState::Alive(v) => match v.details() {
                Some(d) => (d.name().as_str().to_string(), d.process_id().value() as u32, false),
                None => return CallbackProgression::Continue,
            },
            NodeState::Dead(v) => match v.details() {
                Some(d) => (d.name().as_str().to_string(), d.process_id().value() as u32, true),
                None => return CallbackProgression::Continue,
            },
            _ => return CallbackProgression::Continue,
        };
        if n == name {
            out = if dead { Peer::Dead(pid) } else { Peer::Alive(pid) };
            return CallbackProgression::Stop;
        }
        CallbackProgression::Continue
    });
    out
}

/// Looks up the node of process `pid` among the nodes of run `run`
/// (`odin-ftc/<run>/…`): what the plant uses to watch the controller whose
/// acknowledgement announced `pid`.
pub fn peer_by_pid(cfg: &Config, run: &str, pid: u32) -> Peer {
    let prefix = format!("odin-ftc/{run}/");
    let mut out = Peer::Absent;
    let _ = Node::<ipc::Service>::list(cfg, |s| {
        let (d, dead) = match &s {
            NodeState::Alive(v) => (v.details(), false),
            NodeState::Dead(v) => (v.details(), true),
            _ => return CallbackProgression::Continue,
        };
        if let Some(d) = d {
            if d.process_id().value() as u32 == pid && d.name().as_str().starts_with(&prefix) {
                out = if dead { Peer::Dead(pid) } else { Peer::Alive(pid) };
                if dead {
                    return CallbackProgression::Stop;
                }
            }
        }
        CallbackProgression::Continue
    });
    out
}

/// How a process waits for the next frame (one type for every transport).
pub use crate::Wait;

/// A frame type with its service leaf name. Every sample carries a
/// [`Seal`] (session, MAC) as its iceoryx2 user header.
pub trait Leaf: Debug + ZeroCopySend + Copy + WireFrame + 'static {
    /// The service name's last component.
    const LEAF: &'static str;
    /// Handshake services keep the last sample for late subscribers.
    const HISTORY: usize;
}
impl Leaf for StateFrame {
    const LEAF: &'static str = "state";
    const HISTORY: usize = 0;
}
impl Leaf for CommandFrame {
    const LEAF: &'static str = "command";
    const HISTORY: usize = 0;
}
impl Leaf for ConfigFrame {
    const LEAF: &'static str = "config";
    const HISTORY: usize = 1;
}
impl Leaf for ConfigAck {
    const LEAF: &'static str = "ack";
    const HISTORY: usize = 1;
}

fn service_name(run: &str, leaf: &str) -> Result<ServiceName, IpcError> {
    format!("odin-ftc/{run}/{leaf}").as_str().try_into().map_err(e("service name"))
}

/// The node slots of every service of a run (plant, controller, and room
/// for a cleanup of a dead one's node).
const MAX_NODES: usize = 4;

/// How long a controller waits for its plant to create the run's services
/// (a controller started before its plant opens them as they appear).
pub const SERVICE_WAIT: Duration = Duration::from_secs(10);

/// Bytes of `/dev/shm` the plant's side of a run may take: its services'
/// dynamic configurations, its publishers' data segments, the event
/// management, the global management segment. Measured with iceoryx2 0.10
/// (`du -B1` of a private `/dev/shm` while `serve` waited): 45,056 bytes,
/// 11 pages; with a margin, 16 pages. The plant checks this plus
/// [`SHM_CONTROLLER`] is free before it creates anything.
pub const SHM_PLANT: u64 = 16 * 4096;
/// Bytes of `/dev/shm` the controller's side adds (its publishers' data
/// segments and connections). Measured: 28,672 bytes, 7 pages (73,728 with
/// both sides); with a margin, 10 pages. The controller checks it is free
/// before it opens the services.
pub const SHM_CONTROLLER: u64 = 10 * 4096;

/// The subscriber buffer of a leaf: 1 for the history-1 handshake services, 4 for data.
fn buffer_of<T: Leaf>() -> usize {
    if T::HISTORY > 0 {
        1
    } else {
        4
    }
}

fn mismatch(service: &str, attr: &str, got: impl core::fmt::Display, want: impl core::fmt::Display) -> OpenError {
    OpenError::ServiceMismatch(format!(
        "iceoryx2 service `{service}`: {attr} is {got}, this run's is {want} (another process made the service; a pre-created service never carries a run)"
    ))
}

fn transport(what: &str) -> impl Fn(IpcError) -> OpenError + '_ {
    move |x| OpenError::Transport(format!("{what}: {x}"))
}

/// Which side opens: the plant creates every service of its run (one that
/// exists already was made by someone else: refused), the controller opens
/// them (waiting up to the deadline for its plant to make them).
#[derive(Clone, Copy)]
enum How {
    Create,
    Open { until_ns: u64, waited: Duration },
}

/// The controller's side of [`How::Open`]: `open` again every 5 ms while
/// the service is `absent` (not made yet, or an old one being removed) and
/// the deadline is ahead — unless the run's plant is seen dead, or a signal
/// came; other errors are `opened`'s.
#[allow(clippy::too_many_arguments)]
fn open_when_made<F, E>(
    cfg: &Config,
    run: &str,
    name: &ServiceName,
    (until_ns, waited): (u64, Duration),
    open: impl Fn() -> Result<F, E>,
    absent: impl Fn(&E) -> bool,
    opened: impl Fn(E) -> OpenError,
) -> Result<F, OpenError> {
    loop {
        match open() {
            Ok(f) => return Ok(f),
            Err(e) if absent(&e) && crate::rt::now_ns() < until_ns => {
                if let Peer::Dead(pid) = peer(cfg, &node_name(run, Role::Plant)) {
                    return Err(OpenError::PeerGone(format!("the plant of run `{run}` (pid {pid}) died before it created `{name}`")));
                }
                if let Some(s) = crate::rt::interrupted() {
                    return Err(OpenError::Transport(format!("interrupted by {} while waiting for the plant to create `{name}`", crate::rt::signal_name(s))));
                }
                std::thread::sleep(Duration::from_millis(5));
            }
            Err(e) if absent(&e) => {
                return Err(OpenError::Transport(format!(
                    "iceoryx2 service `{name}` does not exist: no plant created this run within {:.1} s",
                    waited.as_secs_f64()
                )))
            }
            Err(e) => return Err(opened(e)),
        }
    }
}

/// Checks a publish-subscribe service's static configuration, attribute by
/// attribute, against what this run creates.
fn check_pubsub<T: Leaf>(name: &str, sc: &iceoryx2::service::static_config::publish_subscribe::StaticConfig, cfg: &Config) -> Result<(), OpenError> {
    let d = &cfg.defaults.publish_subscribe;
    let counts = [
        ("max_publishers", sc.max_publishers(), 1),
        ("max_subscribers", sc.max_subscribers(), 1),
        ("max_nodes", sc.max_nodes(), MAX_NODES),
        ("history_size", sc.history_size(), T::HISTORY),
        ("subscriber_max_buffer_size", sc.subscriber_max_buffer_size(), buffer_of::<T>()),
        ("subscriber_max_borrowed_samples", sc.subscriber_max_borrowed_samples(), d.subscriber_max_borrowed_samples),
    ];
    for (attr, got, want) in counts {
        if got != want {
            return Err(mismatch(name, attr, got, want));
        }
    }
    if !sc.has_safe_overflow() {
        return Err(mismatch(name, "safe_overflow", false, true));
    }
    let t = sc.message_type_details();
    // SAFETY: type_name only returns the derive's constant.
    let (pn, hn) = unsafe { (<T as ZeroCopySend>::type_name(), <Seal as ZeroCopySend>::type_name()) };
    let types = [
        ("payload type", t.payload.type_name().to_string(), pn.to_string()),
        ("payload size", t.payload.size().to_string(), core::mem::size_of::<T>().to_string()),
        ("payload alignment", t.payload.alignment().to_string(), core::mem::align_of::<T>().to_string()),
        ("user header type", t.user_header.type_name().to_string(), hn.to_string()),
        ("user header size", t.user_header.size().to_string(), core::mem::size_of::<Seal>().to_string()),
        ("user header alignment", t.user_header.alignment().to_string(), core::mem::align_of::<Seal>().to_string()),
    ];
    for (attr, got, want) in types {
        if got != want {
            return Err(mismatch(name, attr, got, want));
        }
    }
    Ok(())
}

/// Checks an event service's static configuration against what this run creates.
fn check_event(name: &str, sc: &iceoryx2::service::static_config::event::StaticConfig, cfg: &Config) -> Result<(), OpenError> {
    let d = &cfg.defaults.event;
    let counts = [
        ("max_notifiers", sc.max_notifiers(), 1),
        ("max_listeners", sc.max_listeners(), 1),
        ("max_nodes", sc.max_nodes(), MAX_NODES),
        ("event_id_max_value", sc.event_id_max_value(), d.event_id_max_value),
    ];
    for (attr, got, want) in counts {
        if got != want {
            return Err(mismatch(name, attr, got, want));
        }
    }
    let ev = |o: Option<EventId>| o.map(|e| e.as_value().to_string()).unwrap_or_else(|| "none".into());
    let events = [
        ("notifier_created_event", ev(sc.notifier_created_event()), ev(d.notifier_created_event.map(EventId::new))),
        ("notifier_dropped_event", ev(sc.notifier_dropped_event()), ev(d.notifier_dropped_event.map(EventId::new))),
        ("notifier_dead_event", ev(sc.notifier_dead_event()), ev(d.notifier_dead_event.map(EventId::new))),
        ("deadline", format!("{:?}", sc.deadline()), format!("{:?}", d.deadline)),
    ];
    for (attr, got, want) in events {
        if got != want {
            return Err(mismatch(name, attr, got, want));
        }
    }
    Ok(())
}

/// Opens (controller) or creates (plant) the publish-subscribe service of
/// `T` and checks its static configuration.
fn pubsub<T: Leaf>(
    node: &Node<ipc::Service>,
    cfg: &Config,
    run: &str,
    how: How,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, Seal>, OpenError> {
    let name = service_name(run, T::LEAF).map_err(transport("service name"))?;
    let builder = || {
        let b = node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .user_header::<Seal>()
            .max_publishers(1)
            .max_subscribers(1)
            .max_nodes(MAX_NODES)
            .enable_safe_overflow(true)
            .subscriber_max_buffer_size(buffer_of::<T>());
        if T::HISTORY > 0 {
            b.history_size(T::HISTORY)
        } else {
            b
        }
    };
    use iceoryx2::service::builder::publish_subscribe::{PublishSubscribeCreateError as C, PublishSubscribeOpenError as O};
    let opened = |e: O| match e {
        O::IncompatibleTypes => mismatch(
            name.as_str(),
            "payload or user header type",
            "another type",
            format!("{} with user header {}", unsafe { <T as ZeroCopySend>::type_name() }, unsafe { <Seal as ZeroCopySend>::type_name() }),
        ),
        O::DoesNotSupportRequestedMinBufferSize => mismatch(name.as_str(), "subscriber_max_buffer_size", "smaller", buffer_of::<T>()),
        O::DoesNotSupportRequestedMinHistorySize => mismatch(name.as_str(), "history_size", "smaller", T::HISTORY),
        O::DoesNotSupportRequestedAmountOfPublishers => mismatch(name.as_str(), "max_publishers", "smaller", 1),
        O::DoesNotSupportRequestedAmountOfSubscribers => mismatch(name.as_str(), "max_subscribers", "smaller", 1),
        O::DoesNotSupportRequestedAmountOfNodes => mismatch(name.as_str(), "max_nodes", "smaller", MAX_NODES),
        O::IncompatibleOverflowBehavior => mismatch(name.as_str(), "safe_overflow", false, true),
        O::IncompatibleMessagingPattern => mismatch(name.as_str(), "messaging pattern", "another", "publish-subscribe"),
        e => OpenError::Transport(format!("iceoryx2 service `{name}`: opening: {e:?}")),
    };
    let f = match how {
        How::Create => match builder().create() {
            Ok(f) => f,
            Err(C::AlreadyExists) | Err(C::IsBeingCreatedByAnotherInstance) => {
                // Say what differs, if anything; refused either way.
                let found = builder().open().map_err(opened)?;
                check_pubsub::<T>(name.as_str(), found.static_config(), cfg)?;
                return Err(pre_created(name.as_str()));
            }
            Err(e) => return Err(OpenError::Transport(format!("iceoryx2 service `{name}`: creating: {e:?}"))),
        },
        How::Open { until_ns, waited } => {
            open_when_made(cfg, run, &name, (until_ns, waited), || builder().open(), |e| matches!(e, O::DoesNotExist | O::IsMarkedForDestruction), opened)?
        }
    };
    check_pubsub::<T>(name.as_str(), f.static_config(), cfg)?;
    Ok(f)
}

fn pre_created(name: &str) -> OpenError {
    OpenError::ServiceMismatch(format!(
        "iceoryx2 service `{name}` exists before this plant created it: another process made it (its configuration is this run's; a pre-created service never carries a run — use a fresh --run-id)"
    ))
}

/// The event service `<leaf>.ev`, created (plant) or opened (controller), checked.
fn event(
    node: &Node<ipc::Service>,
    cfg: &Config,
    run: &str,
    leaf: &str,
    how: How,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, OpenError> {
    let name = service_name(run, &format!("{leaf}.ev")).map_err(transport("service name"))?;
    let builder = || node.service_builder(&name).event().max_notifiers(1).max_listeners(1).max_nodes(MAX_NODES);
    use iceoryx2::service::builder::event::{EventCreateError as C, EventOpenError as O};
    let opened = |e: O| match e {
        O::DoesNotSupportRequestedAmountOfNotifiers => mismatch(name.as_str(), "max_notifiers", "smaller", 1),
        O::DoesNotSupportRequestedAmountOfListeners => mismatch(name.as_str(), "max_listeners", "smaller", 1),
        O::DoesNotSupportRequestedAmountOfNodes => mismatch(name.as_str(), "max_nodes", "smaller", MAX_NODES),
        O::DoesNotSupportRequestedMaxEventId => mismatch(name.as_str(), "event_id_max_value", "smaller", cfg.defaults.event.event_id_max_value),
        O::IncompatibleMessagingPattern => mismatch(name.as_str(), "messaging pattern", "another", "event"),
        O::IncompatibleDeadline => mismatch(name.as_str(), "deadline", "another", format!("{:?}", cfg.defaults.event.deadline)),
        O::IncompatibleNotifierCreatedEvent => {
            mismatch(name.as_str(), "notifier_created_event", "another", format!("{:?}", cfg.defaults.event.notifier_created_event))
        }
        O::IncompatibleNotifierDroppedEvent => {
            mismatch(name.as_str(), "notifier_dropped_event", "another", format!("{:?}", cfg.defaults.event.notifier_dropped_event))
        }
        O::IncompatibleNotifierDeadEvent => mismatch(name.as_str(), "notifier_dead_event", "another", format!("{:?}", cfg.defaults.event.notifier_dead_event)),
        e => OpenError::Transport(format!("iceoryx2 service `{name}`: opening: {e:?}")),
    };
    let f = match how {
        How::Create => match builder().create() {
            Ok(f) => f,
            Err(C::AlreadyExists) | Err(C::IsBeingCreatedByAnotherInstance) => {
                let found = builder().open().map_err(opened)?;
                check_event(name.as_str(), found.static_config(), cfg)?;
                return Err(pre_created(name.as_str()));
            }
            Err(e) => return Err(OpenError::Transport(format!("iceoryx2 service `{name}`: creating: {e:?}"))),
        },
        How::Open { until_ns, waited } => {
            open_when_made(cfg, run, &name, (until_ns, waited), || builder().open(), |e| matches!(e, O::DoesNotExist | O::IsMarkedForDestruction), opened)?
        }
    };
    check_event(name.as_str(), f.static_config(), cfg)?;
    Ok(f)
}

/// One side's ports: data out (`Tx`), data in (`Rx`), handshake out/in.
pub struct Endpoint<Tx: Leaf, Rx: Leaf, HTx: Leaf, HRx: Leaf> {
    /// This process's node.
    pub node: Node<ipc::Service>,
    /// The run id.
    pub run: String,
    /// The configuration all nodes of the project use.
    pub cfg: Config,
    /// How to wait for `Rx`.
    pub wait: Wait,
    tx: Publisher<ipc::Service, Tx, Seal>,
    rx: Subscriber<ipc::Service, Rx, Seal>,
    htx: Publisher<ipc::Service, HTx, Seal>,
    hrx: Subscriber<ipc::Service, HRx, Seal>,
    notifier: Notifier<ipc::Service>,
    listener: Listener<ipc::Service>,
    listener_fd: i32,
}

/// The plant's endpoint.
pub type PlantEndpoint = Endpoint<StateFrame, CommandFrame, ConfigFrame, ConfigAck>;
/// The controller's endpoint.
pub type ControllerEndpoint = Endpoint<CommandFrame, StateFrame, ConfigAck, ConfigFrame>;

impl<Tx: Leaf, Rx: Leaf, HTx: Leaf, HRx: Leaf> Endpoint<Tx, Rx, HTx, HRx> {
    /// Creates the node and the run's services (the plant: refused when one
    /// exists already) or opens them (the controller: waiting up to
    /// [`SERVICE_WAIT`] for its plant), checks each one's static
    /// configuration against the run's ([`OpenError::ServiceMismatch`]
    /// naming the service and the attribute), and makes sure `/dev/shm` has
    /// room for the segments before they are made and backs them with
    /// memory after ([`OpenError::ShmExhausted`], never SIGBUS).
    pub fn open(cfg: &Config, run: &str, role: Role, wait: Wait) -> Result<Self, OpenError> {
        Self::open_waiting(cfg, run, role, wait, SERVICE_WAIT)
    }

    /// [`Endpoint::open`], a controller waiting up to `service_wait` for its
    /// plant to create the services (`controller run --config-timeout-ms`).
    pub fn open_waiting(cfg: &Config, run: &str, role: Role, wait: Wait, service_wait: Duration) -> Result<Self, OpenError> {
        let how = match role {
            Role::Plant => How::Create,
            Role::Controller => How::Open { until_ns: crate::rt::now_ns().saturating_add(service_wait.as_nanos() as u64), waited: service_wait },
        };
        let shm = std::path::Path::new(crate::root::SHM_DIR);
        let (need, what) = match role {
            Role::Plant => (SHM_PLANT + SHM_CONTROLLER, "the iceoryx2 segments of a run (plant and controller)"),
            Role::Controller => (SHM_CONTROLLER, "the controller's iceoryx2 segments"),
        };
        crate::root::check_free(shm, need, what).map_err(|e| OpenError::ShmExhausted(e.to_string()))?;
        let name = node_name(run, role);
        let node = NodeBuilder::new()
            .name(&name.as_str().try_into().map_err(|x| OpenError::Transport(format!("node name: {x:?}")))?)
            .config(cfg)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|x| OpenError::Transport(format!("creating node: {x:?}")))?;
        let tx = pubsub::<Tx>(&node, cfg, run, how)?.publisher_builder().create().map_err(|x| OpenError::Transport(format!("publisher: {x:?}")))?;
        let rx = pubsub::<Rx>(&node, cfg, run, how)?.subscriber_builder().create().map_err(|x| OpenError::Transport(format!("subscriber: {x:?}")))?;
        let htx = pubsub::<HTx>(&node, cfg, run, how)?.publisher_builder().create().map_err(|x| OpenError::Transport(format!("publisher: {x:?}")))?;
        let hrx = pubsub::<HRx>(&node, cfg, run, how)?
            .subscriber_builder()
            .history_request(HRx::HISTORY)
            .create()
            .map_err(|x| OpenError::Transport(format!("subscriber: {x:?}")))?;
        let notifier = event(&node, cfg, run, Tx::LEAF, how)?.notifier_builder().create().map_err(|x| OpenError::Transport(format!("notifier: {x:?}")))?;
        let listener = event(&node, cfg, run, Rx::LEAF, how)?.listener_builder().create().map_err(|x| OpenError::Transport(format!("listener: {x:?}")))?;
        // Every page of our segments backed now: a later write never meets a full /dev/shm.
        crate::root::reserve_shm(shm, &crate::root::iox_prefix()).map_err(|e| OpenError::ShmExhausted(e.to_string()))?;
        // SAFETY: the descriptor is only polled, never closed; it lives as long as the listener.
        let listener_fd = unsafe { listener.file_descriptor().native_handle() };
        Ok(Self { node, run: run.to_string(), cfg: cfg.clone(), wait, tx, rx, htx, hrx, notifier, listener, listener_fd })
    }

    /// Publishes a data frame with its seal (and notifies the peer in event mode).
    #[inline]
    pub fn send(&self, v: Tx, seal: Seal) -> Result<(), IpcError> {
        let mut s = self.tx.loan_uninit().map_err(e("loan"))?;
        *s.user_header_mut() = seal;
        s.write_payload(v).send().map_err(e("send"))?;
        if self.wait == Wait::Event {
            self.notifier.notify().map_err(e("notify"))?;
        }
        Ok(())
    }

    /// The next data frame and its seal, if one is there.
    #[inline]
    pub fn try_recv(&self) -> Result<Option<(Rx, Seal)>, IpcError> {
        Ok(self.rx.receive().map_err(e("receive"))?.map(|s| (*s, *s.user_header())))
    }

    /// Waits for a data frame that `accept` admits (given the frame and its
    /// seal; a refused one is dropped and the wait goes on) until the
    /// absolute time `deadline_ns`. Event mode sleeps on the notification in
    /// slices of at most `slice` (so the caller can check its peer); busy
    /// mode spins.
    #[inline]
    pub fn recv_until(&self, deadline_ns: u64, slice: Duration, mut accept: impl FnMut(&Rx, &Seal) -> bool) -> Result<Option<Rx>, IpcError> {
        let mut spins = 0u32;
        loop {
            while let Some((v, seal)) = self.try_recv()? {
                if accept(&v, &seal) {
                    return Ok(Some(v));
                }
            }
            let now = crate::rt::now_ns();
            if now >= deadline_ns {
                return Ok(None);
            }
            match self.wait {
                // Spin; after ~50 µs of spinning, yield between polls so an
                // oversubscribed machine can still run the peer.
                Wait::Busy => {
                    spins = spins.saturating_add(1);
                    if spins < 20_000 {
                        core::hint::spin_loop()
                    } else {
                        std::thread::yield_now()
                    }
                }
                Wait::Event => {
                    let left = Duration::from_nanos(deadline_ns - now).min(slice);
                    if crate::rt::wait_readable(self.listener_fd, left) {
                        self.listener.try_wait(|_| {}).map_err(e("listener"))?;
                    }
                }
            }
        }
    }

    /// Publishes a handshake frame with its seal.
    pub fn send_handshake(&self, v: HTx, seal: Seal) -> Result<(), IpcError> {
        let mut s = self.htx.loan_uninit().map_err(e("loan"))?;
        *s.user_header_mut() = seal;
        s.write_payload(v).send().map(|_| ()).map_err(e("send"))
    }

    /// Delivers the handshake history to subscribers that connected since it
    /// was sent (iceoryx2 connects new subscribers on the publisher's side).
    pub fn refresh_handshake(&self) -> Result<(), IpcError> {
        use iceoryx2::port::update_connections::UpdateConnections;
        self.htx.update_connections().map_err(e("update connections"))
    }

    /// The latest handshake frame that `accept` admits (given the frame and
    /// its seal), if any; refused ones are dropped.
    pub fn try_recv_handshake(&self, mut accept: impl FnMut(&HRx, &Seal) -> bool) -> Result<Option<HRx>, IpcError> {
        let mut last = None;
        while let Some(s) = self.hrx.receive().map_err(e("receive"))? {
            if accept(&s, s.user_header()) {
                last = Some(*s);
            }
        }
        Ok(last)
    }

    /// Liveness of the other side of this run.
    pub fn peer(&self, role: Role) -> Peer {
        peer(&self.cfg, &node_name(&self.run, role))
    }
}
