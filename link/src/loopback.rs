//! An in-memory port pair (the loopback device of a network stack, as in
//! smoltcp's `Loopback`): [`pair`] gives a [`PlantPort`] and a
//! [`ControllerPort`] joined by bounded channels, one per frame kind, so a
//! real controller can run on a thread at the other end of a link without
//! a process, a socket or shared memory. Frames arrive whole, in order and
//! at once: whatever goes wrong on this link was put there on purpose
//! ([`super::FaultyPort`]).
//!
//! The channels are `std::sync::mpsc::sync_channel`s (fixed-capacity
//! arrays, no allocation per frame). The peer's liveness is whether the
//! other end still exists.

use crate::rt::now_ns;
use crate::{ControllerPort, Liveness, PlantPort, PortStats, RecvError, SendError, Wait};
use shared::frame::{CommandFrame, ConfigAck, ConfigFrame, StateFrame};
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError, SyncSender, TryRecvError, TrySendError};
use std::sync::Arc;
use std::time::Duration;

/// Frames each direction can hold before a send fails.
pub const CAPACITY: usize = 4096;

/// The plant's end.
pub struct LoopPlant {
    cfg: SyncSender<ConfigFrame>,
    ack: Receiver<ConfigAck>,
    state: SyncSender<StateFrame>,
    cmd: Receiver<CommandFrame>,
    token: Arc<()>,
    stats: PortStats,
}

/// The controller's end.
pub struct LoopController {
    cfg: Receiver<ConfigFrame>,
    ack: SyncSender<ConfigAck>,
    state: Receiver<StateFrame>,
    cmd: SyncSender<CommandFrame>,
    token: Arc<()>,
    stats: PortStats,
}

/// A connected pair.
pub fn pair() -> (LoopPlant, LoopController) {
    let (cfg_tx, cfg_rx) = sync_channel(8);
    let (ack_tx, ack_rx) = sync_channel(8);
    let (st_tx, st_rx) = sync_channel(CAPACITY);
    let (cmd_tx, cmd_rx) = sync_channel(CAPACITY);
    let token = Arc::new(());
    (
        LoopPlant { cfg: cfg_tx, ack: ack_rx, state: st_tx, cmd: cmd_rx, token: token.clone(), stats: PortStats::default() },
        LoopController { cfg: cfg_rx, ack: ack_tx, state: st_rx, cmd: cmd_tx, token, stats: PortStats::default() },
    )
}

fn send<T>(tx: &SyncSender<T>, v: T, stats: &mut PortStats) -> Result<(), SendError> {
    match tx.try_send(v) {
        Ok(()) => {
            stats.sent += 1;
            Ok(())
        }
        Err(TrySendError::Full(_)) => Err(SendError::Transport(format!("loopback: {CAPACITY} frames unread"))),
        Err(TrySendError::Disconnected(_)) => Err(SendError::PeerGone("loopback: the other end is gone".into())),
    }
}

fn recv_until<T>(rx: &Receiver<T>, deadline_ns: u64, stats: &mut PortStats) -> Result<Option<T>, RecvError> {
    let now = now_ns();
    let r = if deadline_ns <= now {
        rx.try_recv().map_err(|e| match e {
            TryRecvError::Empty => RecvTimeoutError::Timeout,
            TryRecvError::Disconnected => RecvTimeoutError::Disconnected,
        })
    } else {
        rx.recv_timeout(Duration::from_nanos(deadline_ns - now))
    };
    match r {
        Ok(v) => {
            stats.received += 1;
            Ok(Some(v))
        }
        Err(RecvTimeoutError::Timeout) => Ok(None),
        Err(RecvTimeoutError::Disconnected) => Err(RecvError::PeerGone("loopback: the other end is gone".into())),
    }
}

fn liveness(token: &Arc<()>) -> Liveness {
    if Arc::strong_count(token) > 1 {
        Liveness::Alive
    } else {
        Liveness::Dead
    }
}

impl PlantPort for LoopPlant {
    fn transport(&self) -> &'static str {
        "loopback"
    }
    fn wait(&self) -> Wait {
        Wait::Event
    }
    fn connect_args(&self) -> Vec<String> {
        Vec::new()
    }
    fn send_config(&mut self, cfg: &ConfigFrame) -> Result<(), SendError> {
        match self.cfg.try_send(*cfg) {
            // A re-sent configuration the controller has not read yet: nothing lost.
            Ok(()) | Err(TrySendError::Full(_)) => {
                self.stats.sent += 1;
                Ok(())
            }
            Err(TrySendError::Disconnected(_)) => Err(SendError::PeerGone("loopback: the other end is gone".into())),
        }
    }
    fn poll_ack(&mut self) -> Result<Option<ConfigAck>, RecvError> {
        let mut last = None;
        while let Some(a) = recv_until(&self.ack, 0, &mut self.stats)? {
            last = Some(a);
        }
        Ok(last)
    }
    fn send_state(&mut self, st: &StateFrame) -> Result<(), SendError> {
        send(&self.state, *st, &mut self.stats)
    }
    fn recv_command_until(&mut self, deadline_ns: u64) -> Result<Option<CommandFrame>, RecvError> {
        recv_until(&self.cmd, deadline_ns, &mut self.stats)
    }
    fn peer(&mut self, _pid: u32) -> Liveness {
        liveness(&self.token)
    }
    fn stats(&self) -> PortStats {
        self.stats
    }
}

impl ControllerPort for LoopController {
    fn transport(&self) -> &'static str {
        "loopback"
    }
    fn wait(&self) -> Wait {
        Wait::Event
    }
    fn recv_config_until(&mut self, deadline_ns: u64) -> Result<Option<ConfigFrame>, RecvError> {
        recv_until(&self.cfg, deadline_ns, &mut self.stats)
    }
    fn send_ack(&mut self, ack: &ConfigAck) -> Result<(), SendError> {
        send(&self.ack, *ack, &mut self.stats)
    }
    fn recv_state_until(&mut self, deadline_ns: u64) -> Result<Option<StateFrame>, RecvError> {
        recv_until(&self.state, deadline_ns, &mut self.stats)
    }
    fn send_command(&mut self, cmd: &CommandFrame) -> Result<(), SendError> {
        send(&self.cmd, *cmd, &mut self.stats)
    }
    fn peer(&mut self) -> Liveness {
        liveness(&self.token)
    }
    fn stats(&self) -> PortStats {
        self.stats
    }
}
