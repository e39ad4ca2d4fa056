//! The link over iceoryx2 shared memory: [`Iox2Plant`] and [`Iox2Controller`].
//!
//! The services of run `<run>` (all under the project's prefix and root,
//! see [`crate::ipc`]):
//!
//! | service | payload type name | direction | QoS |
//! |---|---|---|---|
//! | `odin-ftc/<run>/config` | `odin_ftc::ConfigFrame::v2` | plant → controller | history 1 |
//! | `odin-ftc/<run>/ack` | `odin_ftc::ConfigAck::v2` | controller → plant | history 1 |
//! | `odin-ftc/<run>/state` | `odin_ftc::StateFrame::v2` | plant → controller | buffer 4, safe overflow |
//! | `odin-ftc/<run>/state.ev` | event | plant notifies after each state (event mode) | — |
//! | `odin-ftc/<run>/command` | `odin_ftc::CommandFrame::v2` | controller → plant | buffer 4, safe overflow |
//! | `odin-ftc/<run>/command.ev` | event | controller notifies after each command (event mode) | — |
//!
//! Liveness: iceoryx2 has no daemon; a node's liveness is a lock its process
//! holds. [`Iox2Plant::peer`] looks the controller up **by the pid of its
//! acknowledgement** among this run's nodes (never by node name alone, so a
//! stale node with the same name cannot stand in for the live controller),
//! then asks `/proc` whether the process is stopped.
//!
//! Issue 13: every sample carries a [`Seal`] (the run's session nonce and
//! the SipHash-2-4 tag of the frame's bytes under the run key,
//! [`shared::auth`]) as its iceoryx2 user header (type name
//! `odin_ftc::Seal::v1`, 16 bytes). A sample whose seal does not open is
//! dropped and counted in [`PortStats::rejected`], never delivered. The
//! plant's port makes the run key ([`RunKey`]) and hands it to the
//! controller in a 0600 file (`connect_args` carries `--key-file`).

use crate::ipc::{self, ControllerEndpoint, IpcError, Peer, PlantEndpoint, Role};
use crate::root::key::RunKey;
use crate::{local_process, ControllerPort, Liveness, OpenError, PlantPort, PortStats, RecvError, SendError, Wait};
use core::time::Duration;
use shared::auth::{Key, Seal};
use shared::frame::{CommandFrame, ConfigAck, ConfigFrame, StateFrame};
use shared::guard::GuardStats;

fn tx(e: IpcError) -> SendError {
    SendError::Transport(e.0)
}
fn rx(e: IpcError) -> RecvError {
    RecvError::Transport(e.0)
}

fn wait_for(deadline_ns: u64) -> Duration {
    Duration::from_nanos(deadline_ns.saturating_sub(crate::rt::now_ns()).max(1))
}

/// Admits a frame whose seal opens under `key` in `session` (`None`: any
/// session whose tag verifies); counts a refusal in `rejected`.
#[inline]
fn admit<F: shared::auth::WireFrame>(key: &Key, session: Option<u64>, f: &F, seal: &Seal, rejected: &mut GuardStats) -> bool {
    match key.open_frame(session, f, seal) {
        Ok(_) => true,
        Err(r) => {
            rejected.count(r);
            false
        }
    }
}

/// The plant's end over iceoryx2.
pub struct Iox2Plant {
    ep: PlantEndpoint,
    key: RunKey,
    sent_nonce: Option<u64>,
    /// The run's frame session once acknowledged ([`crate::fresh`]).
    run_session: u64,
    stats: PortStats,
}

impl Iox2Plant {
    /// Creates the plant's node for `run` and opens every service of the
    /// run, with a fresh run key handed over in the private root.
    pub fn open(run: &str, wait: Wait) -> Result<Self, OpenError> {
        let key = RunKey::generate(run).map_err(OpenError::Transport)?;
        Self::open_keyed(run, wait, key)
    }
    /// [`Iox2Plant::open`] with a given key (`serve --key-file`).
    pub fn open_keyed(run: &str, wait: Wait, key: RunKey) -> Result<Self, OpenError> {
        let cfg = ipc::secure_config().map_err(|e| OpenError::Transport(e.0))?;
        let ep = PlantEndpoint::open(&cfg, run, Role::Plant, wait)?;
        // The global management segment the first node created (0666 in iceoryx2 0.10).
        ipc::secure_root().map_err(|e| OpenError::Transport(e.0))?;
        Ok(Self { ep, key, sent_nonce: None, run_session: 0, stats: PortStats::default() })
    }
    /// The run id.
    pub fn run(&self) -> &str {
        &self.ep.run
    }
    /// The endpoint (for diagnostics).
    pub fn endpoint(&self) -> &PlantEndpoint {
        &self.ep
    }
}

impl PlantPort for Iox2Plant {
    fn transport(&self) -> &'static str {
        "iceoryx2"
    }
    fn wait(&self) -> Wait {
        self.ep.wait
    }
    fn connect_args(&self) -> Vec<String> {
        vec!["--run-id".into(), self.ep.run.clone()]
    }
    fn run_key(&self) -> Option<&RunKey> {
        Some(&self.key)
    }
    fn send_config(&mut self, cfg: &ConfigFrame) -> Result<(), SendError> {
        if self.sent_nonce != Some(cfg.nonce) {
            self.ep.send_handshake(*cfg, self.key.key().seal_frame(cfg.nonce, cfg)).map_err(tx)?;
            self.sent_nonce = Some(cfg.nonce);
            self.stats.sent += 1;
        }
        // iceoryx2 delivers the history to subscribers that connected since.
        self.ep.refresh_handshake().map_err(tx)
    }
    fn poll_ack(&mut self) -> Result<Option<ConfigAck>, RecvError> {
        let (key, session, stats) = (self.key.key(), self.sent_nonce, &mut self.stats);
        let Some(session) = session else { return Ok(None) };
        let a = self
            .ep
            .try_recv_handshake(|a: &ConfigAck, seal| {
                let r = key.open_frame(Some(session), a, seal).and_then(|_| crate::fresh::plant_run_session(key, session, a));
                stats.handshake.ack(r.err());
                match r {
                    Ok(_) => true,
                    Err(r) => {
                        stats.rejected.count(r);
                        false
                    }
                }
            })
            .map_err(rx)?;
        if let Some(a) = &a {
            self.run_session = key.run_session(session, a.controller_nonce);
            self.stats.received += 1;
        }
        Ok(a)
    }
    #[inline]
    fn send_state(&mut self, st: &StateFrame) -> Result<(), SendError> {
        let seal = self.key.key().seal_frame(self.run_session, st);
        self.ep.send(*st, seal).map_err(tx)?;
        self.stats.sent += 1;
        Ok(())
    }
    #[inline]
    fn recv_command_until(&mut self, deadline_ns: u64) -> Result<Option<CommandFrame>, RecvError> {
        let (key, session, rej) = (self.key.key(), self.run_session, &mut self.stats.rejected);
        let c = self.ep.recv_until(deadline_ns, wait_for(deadline_ns), |c, seal| admit(key, Some(session), c, seal, rej)).map_err(rx)?;
        self.stats.received += c.is_some() as u64;
        Ok(c)
    }
    fn peer(&mut self, pid: u32) -> Liveness {
        if pid == 0 {
            return Liveness::Unknown;
        }
        match ipc::peer_by_pid(&self.ep.cfg, &self.ep.run, pid) {
            Peer::Dead(_) => Liveness::Dead,
            // Alive or not (yet) listed: the process itself tells the rest.
            Peer::Alive(_) | Peer::Absent => local_process(pid),
        }
    }
    fn stats(&self) -> PortStats {
        self.stats
    }
}

/// The controller's end over iceoryx2.
pub struct Iox2Controller {
    ep: ControllerEndpoint,
    key: Key,
    fresh: crate::fresh::ControllerFresh,
    stats: PortStats,
}

impl Iox2Controller {
    /// Creates the controller's node for `run` and opens every service
    /// (waiting up to `service_wait` for its plant to create them); only
    /// frames sealed under `key` are delivered.
    pub fn open(run: &str, wait: Wait, key: Key, service_wait: core::time::Duration) -> Result<Self, OpenError> {
        let cfg = ipc::secure_config().map_err(|e| OpenError::Transport(e.0))?;
        let ep = ControllerEndpoint::open_waiting(&cfg, run, Role::Controller, wait, service_wait)?;
        ipc::secure_root().map_err(|e| OpenError::Transport(e.0))?;
        Ok(Self { ep, key, fresh: crate::fresh::ControllerFresh::default(), stats: PortStats::default() })
    }
    /// Changes the wake-up mode (to the one the plant's configuration asks for).
    pub fn set_wait(&mut self, w: Wait) {
        self.ep.wait = w;
    }
}

impl ControllerPort for Iox2Controller {
    fn transport(&self) -> &'static str {
        "iceoryx2"
    }
    fn wait(&self) -> Wait {
        self.ep.wait
    }
    fn recv_config_until(&mut self, deadline_ns: u64) -> Result<Option<ConfigFrame>, RecvError> {
        if let Some(f) = self.fresh.take_pending() {
            return Ok(Some(f));
        }
        loop {
            let (key, rej) = (&self.key, &mut self.stats.rejected);
            // A configuration's seal must verify, and carry the session its nonce names.
            let accept = |f: &ConfigFrame, seal: &Seal| {
                admit(key, None, f, seal, rej) && {
                    if seal.session != f.nonce {
                        rej.count(shared::guard::Reject::Session);
                    }
                    seal.session == f.nonce
                }
            };
            if let Some(f) = self.ep.try_recv_handshake(accept).map_err(rx)? {
                self.stats.received += 1;
                self.fresh.configured(&f).map_err(RecvError::Transport)?;
                return Ok(Some(f));
            }
            let now = crate::rt::now_ns();
            if now >= deadline_ns {
                return Ok(None);
            }
            std::thread::sleep(Duration::from_nanos((deadline_ns - now).min(1_000_000)));
        }
    }
    fn send_ack(&mut self, ack: &ConfigAck) -> Result<(), SendError> {
        let (a, session) = self.fresh.ack(&self.key, ack);
        self.ep.send_handshake(a, self.key.seal_frame(session, &a)).map_err(tx)?;
        self.stats.sent += 1;
        Ok(())
    }
    #[inline]
    fn recv_state_until(&mut self, deadline_ns: u64) -> Result<Option<StateFrame>, RecvError> {
        let (key, session, rej) = (&self.key, self.fresh.run_session(), &mut self.stats.rejected);
        let s = self.ep.recv_until(deadline_ns, wait_for(deadline_ns), |s, seal| admit(key, Some(session), s, seal, rej)).map_err(rx)?;
        if s.is_some() {
            self.stats.received += 1;
            self.fresh.state_received();
        }
        Ok(s)
    }
    #[inline]
    fn send_command(&mut self, cmd: &CommandFrame) -> Result<(), SendError> {
        self.ep.send(*cmd, self.key.seal_frame(self.fresh.run_session(), cmd)).map_err(tx)?;
        self.stats.sent += 1;
        Ok(())
    }
    fn peer(&mut self) -> Liveness {
        match self.ep.peer(Role::Plant) {
            Peer::Alive(pid) => local_process(pid),
            Peer::Dead(_) => Liveness::Dead,
            Peer::Absent => Liveness::Unknown,
        }
    }
    fn stats(&self) -> PortStats {
        self.stats
    }
}
