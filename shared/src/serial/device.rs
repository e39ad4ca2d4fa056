//! The controller's side of the serial protocol: the [`Controller`] a
//! firmware (or a test board) implements, and the [`Device`] that drives it
//! from the bytes of the line.

use super::{keystore, Ack, Command, Fault, Kind, Msg, Rx, Tx, MAX_WIRE, REASON_BYTES};
use crate::auth::Key;
use crate::frame::{ConfigFrame, StateFrame};

/// What a controller behind a serial line does: the firmware and the test
/// boards implement it; [`Device`] drives it from the bytes.
pub trait Controller {
    /// Validates and takes a configuration; on refusal writes the reason
    /// into `reason` (UTF-8) and returns false.
    fn configure(&mut self, cfg: &ConfigFrame, reason: &mut [u8; REASON_BYTES]) -> bool;
    /// One step (only called once configured).
    fn step(&mut self, st: &StateFrame) -> Command;
    /// `(Hz, instructions, ticks)` of the step clock and its calibration (zeros: none).
    fn calibration(&self) -> (u32, u32, u32) {
        (0, 0, 0)
    }
}

/// The board's run key, or why it has none ([`keystore::parse`] of its key store).
pub type BoardKey = Result<Key, keystore::KeystoreError>;

/// The controller's side of the protocol: bytes in, frames out.
///
/// It verifies every frame under the board's key ([`BoardKey`]) and seals
/// every answer; a `Config` it cannot authenticate is answered, while not
/// configured, by a refusing `Ack` naming the reason (no key provisioned,
/// or the tag does not verify under this board's key, with the key's id) —
/// never configured from. Any other frame that fails is dropped silently.
pub struct Device {
    /// Receive side (its counters are what `Stats` reports).
    pub rx: Rx,
    tx: Tx,
    configured: bool,
    key: BoardKey,
    /// Configurations taken since boot (the `n` of [`Key::derived_nonce`]).
    taken: u64,
    /// The plant's and this controller's nonces of the last configuration
    /// taken: the same `p` again (a resent `Config`) gets the same `c`.
    nonces: Option<(u64, u64)>,
}

impl Device {
    /// Waiting for a configuration, with the board's key (or the reason it has none).
    pub fn new(key: BoardKey) -> Self {
        let k = key.as_ref().ok().cloned();
        let mut rx = Rx::new();
        rx.key = k.clone();
        Device { rx, tx: Tx::new(k, 0), configured: false, key, taken: 0, nonces: None }
    }

    /// Times the MAC with this up-counting tick clock (wrapping at 2²⁴;
    /// the firmware's SysTick), reported in each command's `mac_ticks`.
    pub fn with_clock(mut self, clock: fn() -> u32) -> Self {
        self.rx.clock = clock;
        self.tx.clock = clock;
        self
    }

    /// Whether a configuration was accepted.
    pub fn configured(&self) -> bool {
        self.configured
    }

    fn unauthenticated(&self, reason: &mut [u8; REASON_BYTES]) {
        use core::fmt::Write;
        let mut w = ReasonWriter { buf: reason, len: 0 };
        let _ = match &self.key {
            Err(e) => write!(w, "no run key provisioned: {e}"),
            Ok(k) => write!(w, "the configuration's MAC does not verify under this board's key (key id {:016x})", k.id()),
        };
    }

    /// A configuration whose tag verified in session `rx.last_session`:
    /// validated, answered in that session, and on acceptance the run
    /// session `(p, c)` for every later frame (see the module docs).
    fn on_config<C: Controller>(&mut self, cfg: &ConfigFrame, ctrl: &mut C, out: &mut [u8; MAX_WIRE]) -> usize {
        let mut reason = [0u8; REASON_BYTES];
        let p = self.rx.last_session;
        let ok = if p != cfg.nonce {
            use core::fmt::Write;
            let _ = write!(ReasonWriter { buf: &mut reason, len: 0 }, "sealed in session {p:#x}, but its nonce is {:#x}", cfg.nonce);
            false
        } else {
            ctrl.configure(cfg, &mut reason)
        };
        self.configured = ok;
        let c = match (ok, &self.key, self.nonces) {
            (false, _, _) | (true, Err(_), _) => 0,
            (true, Ok(_), Some((q, c))) if q == p => c,
            (true, Ok(k), _) => {
                let c = k.derived_nonce(p, self.taken);
                self.taken = self.taken.wrapping_add(1);
                self.nonces = Some((p, c));
                c
            }
        };
        let (hz, ci, ct) = ctrl.calibration();
        self.tx.next_seq = 0;
        self.tx.session = p;
        let ack = Ack {
            accepted: ok,
            nonce: cfg.nonce,
            controller_nonce: c,
            tick_hz: hz,
            calib_insns: ci,
            calib_ticks: ct,
            reason: if ok { [0; REASON_BYTES] } else { reason },
        };
        let n = self.tx.encode(&Msg::Ack(ack), out);
        let run = match (ok, &self.key) {
            (true, Ok(k)) => k.run_session(p, c),
            _ => p,
        };
        self.tx.session = run;
        self.rx.session = Some(run);
        n
    }

    /// Feeds one received byte; when it completes a frame that needs an
    /// answer, encodes the answer into `out` and returns its length (0: nothing to send).
    pub fn on_byte<C: Controller>(&mut self, b: u8, ctrl: &mut C, out: &mut [u8; MAX_WIRE]) -> usize {
        let msg = match self.rx.push(b) {
            Some(Ok((_, m))) => m,
            Some(Err(Fault::Mac)) if self.rx.last_kind == Some(Kind::Config) && !self.configured => {
                let mut reason = [0u8; REASON_BYTES];
                self.unauthenticated(&mut reason);
                let (hz, ci, ct) = ctrl.calibration();
                self.tx.next_seq = 0;
                self.tx.session = 0;
                let ack = Ack { accepted: false, nonce: 0, controller_nonce: 0, tick_hz: hz, calib_insns: ci, calib_ticks: ct, reason };
                return self.tx.encode(&Msg::Ack(ack), out);
            }
            _ => return 0,
        };
        let reply = match msg {
            Msg::Config(cfg) => return self.on_config(&cfg, ctrl, out),
            Msg::State(st) if self.configured => {
                let mut c = ctrl.step(&st);
                c.mac_ticks = self.rx.mac_ticks.saturating_add(self.tx.mac_ticks);
                Msg::Command(c)
            }
            Msg::StatsRequest => Msg::Stats(self.rx.stats),
            _ => {
                self.rx.stats.unexpected = self.rx.stats.unexpected.saturating_add(1);
                return 0;
            }
        };
        self.tx.encode(&reply, out)
    }
}

/// Writes `s` into a reason buffer (cut to fit), for [`Controller::configure`].
pub struct ReasonWriter<'a> {
    /// The buffer.
    pub buf: &'a mut [u8; REASON_BYTES],
    /// Bytes written.
    pub len: usize,
}

impl core::fmt::Write for ReasonWriter<'_> {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        for c in s.chars() {
            let mut b = [0u8; 4];
            let e = c.encode_utf8(&mut b).as_bytes();
            if self.len + e.len() > REASON_BYTES {
                return Ok(());
            }
            self.buf[self.len..self.len + e.len()].copy_from_slice(e);
            self.len += e.len();
        }
        Ok(())
    }
}
