//! The fresh handshake (issue 20), the same on every transport.
//!
//! ```text
//! plant → controller   ConfigFrame { nonce: p, … }            sealed in session p
//! controller → plant   ConfigAck { nonce: p, controller_nonce: c, … }   sealed in session p
//! both ways            StateFrame, CommandFrame               sealed in session s = Key::run_session(p, c)
//! ```
//!
//! `p` is the plant's fresh nonce for the run (from the OS), `c` the
//! controller's, fresh for each configuration it answers. The configuration
//! and the acknowledgement are the handshake; every frame after it is sealed
//! in `s`, which neither side can be made to reuse: a recorded
//! acknowledgement names another `p` (the plant refuses it), a recorded
//! state or command carries another `s` (both refuse it), even under a key
//! file reused across runs. A peer slot (a datagram plant's connected
//! socket) goes only to the sender of an acknowledgement tagged in this
//! run's session; a sender of a mere hello is sent the configuration, never
//! trusted.
//!
//! A controller that acknowledged a configuration keeps listening for a
//! newer one until its first state arrives: a configuration replayed from
//! another run (answered, but no state can follow it) is then replaced by
//! the real plant's ([`crate::RecvError::Superseded`]; `controller run`
//! goes back to the handshake).

use crate::RecvError;
use shared::auth::Key;
use shared::frame::{ConfigAck, ConfigFrame};

/// The controller side's handshake state.
#[derive(Debug, Default)]
pub struct ControllerFresh {
    plant_nonce: Option<u64>,
    nonce: u64,
    run_session: u64,
    period_ns: u64,
    got_state: bool,
    pending: Option<ConfigFrame>,
}

/// What a configuration received after the acknowledgement is.
#[derive(Debug, PartialEq, Eq)]
pub enum Again {
    /// The one acknowledged (the plant missed the acknowledgement): answer it again.
    Same,
    /// Another run's, before any state: it replaces the one acknowledged
    /// (held for the next `recv_config_until`).
    Newer,
    /// Another run's after states of this one arrived: refused (`session`).
    Stale,
}

/// The error a port returns when a newer configuration arrived ([`Again::Newer`]).
pub fn superseded() -> RecvError {
    RecvError::Superseded("a newer configuration arrived before the first state; answer it".into())
}

impl ControllerFresh {
    /// A configuration was taken (its seal verified in session `cfg.nonce`):
    /// a fresh controller nonce for it.
    pub fn configured(&mut self, cfg: &ConfigFrame) -> Result<(), String> {
        self.plant_nonce = Some(cfg.nonce);
        self.nonce = crate::root::key::nonce().map_err(|e| format!("controller nonce: /dev/urandom: {e}"))?;
        self.got_state = false;
        self.run_session = 0;
        self.period_ns = if cfg.control_period_s.is_finite() && cfg.control_period_s > 0.0 { (cfg.control_period_s * 1e9).min(1e9) as u64 } else { 10_000_000 };
        Ok(())
    }
    /// The held newer configuration, if any (made current).
    pub fn take_pending(&mut self) -> Option<ConfigFrame> {
        let f = self.pending.take()?;
        self.configured(&f).ok()?;
        Some(f)
    }
    /// The acknowledgement to send (with this controller's nonce) and the
    /// session to seal it in; from now on frames are sealed in the run session.
    pub fn ack(&mut self, key: &Key, ack: &ConfigAck) -> (ConfigAck, u64) {
        let p = self.plant_nonce.unwrap_or(ack.nonce);
        let mut a = *ack;
        a.controller_nonce = self.nonce;
        self.run_session = key.run_session(p, self.nonce);
        (a, p)
    }
    /// The run's frame session (0 before the acknowledgement: nothing verifies).
    #[inline]
    pub fn run_session(&self) -> u64 {
        self.run_session
    }
    /// The configured control period (how long a full queue is waited for).
    #[inline]
    pub fn period_ns(&self) -> u64 {
        if self.period_ns == 0 {
            10_000_000
        } else {
            self.period_ns
        }
    }
    /// A state of this run arrived.
    #[inline]
    pub fn state_received(&mut self) {
        self.got_state = true;
    }
    /// A configuration (seal verified) arrived after the acknowledgement.
    pub fn again(&mut self, cfg: ConfigFrame) -> Again {
        if Some(cfg.nonce) == self.plant_nonce {
            Again::Same
        } else if !self.got_state {
            self.pending = Some(cfg);
            Again::Newer
        } else {
            Again::Stale
        }
    }
}

/// The plant side: the run session from an acknowledgement that opened in
/// session `p` and names it, or why not (a recorded acknowledgement of
/// another run, one without a controller nonce).
pub fn plant_run_session(key: &Key, p: u64, ack: &ConfigAck) -> Result<u64, shared::guard::Reject> {
    if ack.nonce != p || ack.controller_nonce == 0 {
        return Err(shared::guard::Reject::Session);
    }
    Ok(key.run_session(p, ack.controller_nonce))
}
