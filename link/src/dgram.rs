//! The link over datagram sockets — UDP and Unix domain — for both ends:
//! [`DgramPlant`] and [`DgramController`]. The frames travel byte-encoded
//! ([`shared::frame`]'s `to_bytes`, little-endian, field by field), one frame
//! per datagram; a datagram's kind is its length.
//!
//! | datagram | bytes | direction |
//! |---|---|---|
//! | hello (`ODINHELO` ‖ tag) | [`HELLO_BYTES`] = 16 | controller → plant, every 20 ms until the configuration arrives |
//! | `ConfigFrame` ‖ seal | [`CONFIG_BYTES`] + 16 | plant → controller, repeated until acknowledged |
//! | `ConfigAck` ‖ seal | [`ACK_BYTES`] + 16 | controller → plant (again for each repeated configuration) |
//! | `StateFrame` ‖ seal | [`STATE_BYTES`] + 16 | plant → controller |
//! | `CommandFrame` ‖ seal | [`COMMAND_BYTES`] + 16 | controller → plant |
//!
//! Issue 13: every datagram is sealed ([`Key::seal_wire`]: the frame's bytes,
//! then the run's session nonce and the SipHash-2-4 tag, both u64 LE); the
//! hello is `"ODINHELO"` and its tag under the run key. The plant binds
//! first and learns the controller's address from the first hello whose tag
//! verifies (a process without the key cannot become the run's controller),
//! then connects the socket to it (a connected socket receives only from its
//! peer; datagrams from anyone else never reach the plant's loop). A
//! datagram of a sealed frame's length whose seal does not open is dropped
//! and counted in [`PortStats::rejected`] by kind; any other length is
//! dropped and counted as foreign.
//!
//! Liveness: a connected socket whose peer has closed reports
//! `ECONNREFUSED` on the next send or receive ([`RecvError::PeerGone`]).
//! When the peer is on this machine (Unix sockets, UDP over loopback) its
//! process is watched through `/proc` as well.

use crate::root::key::RunKey;
use crate::sock::{Dgram, Kind};
use crate::{local_process, ControllerPort, Liveness, OpenError, PlantPort, PortStats, RecvError, SendError, Wait};
use shared::auth::{sealed_len, Key, HELLO_BYTES, HELLO_MAGIC};
use shared::frame::{CommandFrame, ConfigAck, ConfigFrame, StateFrame};
#[cfg(doc)]
use shared::frame::{ACK_BYTES, COMMAND_BYTES, CONFIG_BYTES, STATE_BYTES};
use std::io;

const HELLO_LEN: usize = HELLO_BYTES;
const CONFIG_LEN: usize = sealed_len::<ConfigFrame>();
const ACK_LEN: usize = sealed_len::<ConfigAck>();
const STATE_LEN: usize = sealed_len::<StateFrame>();
const COMMAND_LEN: usize = sealed_len::<CommandFrame>();

fn is_hello(b: &[u8]) -> bool {
    b.len() == HELLO_LEN && &b[..8] == HELLO_MAGIC
}

/// Receive buffer: larger than any frame, so an oversized datagram is seen
/// whole (and dropped) rather than truncated into a plausible frame.
const BUF: usize = 2048;

fn gone(e: &io::Error) -> bool {
    matches!(e.kind(), io::ErrorKind::ConnectionRefused | io::ErrorKind::ConnectionReset | io::ErrorKind::NotFound)
}

fn send_err(e: io::Error) -> SendError {
    if gone(&e) {
        SendError::PeerGone(e.to_string())
    } else {
        SendError::Transport(e.to_string())
    }
}

fn recv_err(e: io::Error) -> RecvError {
    if gone(&e) {
        RecvError::PeerGone(e.to_string())
    } else {
        RecvError::Transport(e.to_string())
    }
}

/// How many senders of a verified hello the plant answers at once (issue 20):
/// a hello proves only that its sender once held the key, so it earns the
/// configuration, never the peer slot; the slot goes to the first sender of
/// an acknowledgement tagged in this run's session. A replayed hello costs
/// the plant one configuration per [`CONFIG_RESEND_NS`]; the oldest
/// candidate makes room for a new one.
const MAX_CANDIDATES: usize = 8;
/// How often a candidate is sent the configuration again.
const CONFIG_RESEND_NS: u64 = 20_000_000;

struct Candidate {
    peer: crate::sock::Peer,
    last_sent_ns: Option<u64>,
    heard_ns: u64,
}

/// The plant's end over UDP or a Unix datagram socket.
pub struct DgramPlant {
    sock: Dgram,
    kind: Kind,
    addr: String,
    wait: Wait,
    key: RunKey,
    /// The configuration's nonce: the handshake's session.
    session: u64,
    /// The run's frame session after the acknowledgement ([`Key::run_session`]).
    run_session: u64,
    /// The last control period configured (how long a full queue is waited for).
    period_ns: u64,
    connected: bool,
    candidates: Vec<Candidate>,
    ack: Option<ConfigAck>,
    local_peer: bool,
    buf: [u8; BUF],
    out: [u8; BUF],
    stats: PortStats,
}

impl DgramPlant {
    /// Binds `addr` (UDP `HOST:PORT`, port 0 for an ephemeral one; Unix: a
    /// path or `@abstract-name`), with a fresh run key (in memory only).
    pub fn bind(kind: Kind, addr: &str, wait: Wait) -> Result<Self, OpenError> {
        let key = RunKey::generate(kind.id()).map_err(OpenError::Transport)?;
        Self::bind_keyed(kind, addr, wait, key)
    }
    /// [`DgramPlant::bind`] with a given key (`serve --key-file`).
    pub fn bind_keyed(kind: Kind, addr: &str, wait: Wait, key: RunKey) -> Result<Self, OpenError> {
        let (sock, addr) = Dgram::bind(kind, addr).map_err(|e| OpenError::Transport(format!("{} bind {addr}: {e}", kind.id())))?;
        Ok(Self {
            sock,
            kind,
            addr,
            wait,
            key,
            session: 0,
            run_session: 0,
            period_ns: 10_000_000,
            connected: false,
            candidates: Vec::with_capacity(MAX_CANDIDATES),
            ack: None,
            local_peer: kind == Kind::Uds,
            buf: [0; BUF],
            out: [0; BUF],
            stats: PortStats::default(),
        })
    }
    /// The address the controller must `--connect` to.
    pub fn addr(&self) -> &str {
        &self.addr
    }
    /// True once a controller completed the tagged exchange (the socket is connected to it).
    pub fn connected(&self) -> bool {
        self.connected
    }

    /// Before the peer is known: reads every waiting datagram; a verified
    /// hello makes its sender a candidate, an acknowledgement that opens in
    /// this run's session from anyone makes its sender the peer.
    fn meet(&mut self) -> Result<(), io::Error> {
        while !self.connected {
            let Some((n, from)) = self.sock.recv_from_peer(&mut self.buf)? else { break };
            match n {
                HELLO_LEN if is_hello(&self.buf[..n]) => {
                    self.stats.handshake.hellos += 1;
                    if let Err(r) = self.key.key().open_hello(&self.buf[..n]) {
                        if r == shared::guard::Reject::Mac {
                            self.stats.handshake.hellos_bad_mac += 1;
                        }
                        self.stats.rejected.count(r);
                        continue;
                    }
                    let now = crate::rt::now_ns();
                    match self.candidates.iter_mut().find(|c| c.peer.same(&from)) {
                        Some(c) => c.heard_ns = now,
                        None => {
                            if self.candidates.len() == MAX_CANDIDATES {
                                let oldest = (0..self.candidates.len()).min_by_key(|&i| self.candidates[i].heard_ns).unwrap_or(0);
                                self.candidates.swap_remove(oldest);
                            }
                            self.candidates.push(Candidate { peer: from, last_sent_ns: None, heard_ns: now });
                        }
                    }
                }
                ACK_LEN => match self.key.key().open_wire::<ConfigAck>(Some(self.session), &self.buf[..n]) {
                    Ok((a, _)) if a.nonce == self.session && a.controller_nonce != 0 => {
                        self.sock.connect_peer(&from)?;
                        self.local_peer = match &from {
                            crate::sock::Peer::Udp(a) => a.ip().is_loopback(),
                            crate::sock::Peer::Uds(_) => true,
                        };
                        self.connected = true;
                        self.candidates.clear();
                        self.run_session = self.key.key().run_session(self.session, a.controller_nonce);
                        self.stats.received += 1;
                        self.stats.handshake.ack(None);
                        self.ack = Some(a);
                    }
                    Ok(_) => {
                        self.stats.handshake.ack(Some(shared::guard::Reject::Session));
                        self.stats.rejected.count(shared::guard::Reject::Session);
                    }
                    Err(r) => {
                        self.stats.handshake.ack(Some(r));
                        self.stats.rejected.count(r);
                    }
                },
                _ => self.stats.foreign += 1,
            }
        }
        Ok(())
    }
}

impl PlantPort for DgramPlant {
    fn transport(&self) -> &'static str {
        self.kind.id()
    }
    fn wait(&self) -> Wait {
        self.wait
    }
    fn connect_args(&self) -> Vec<String> {
        vec!["--connect".into(), self.addr.clone()]
    }
    fn run_key(&self) -> Option<&RunKey> {
        Some(&self.key)
    }
    fn send_config(&mut self, cfg: &ConfigFrame) -> Result<(), SendError> {
        if cfg.nonce != self.session {
            self.session = cfg.nonce;
            for c in &mut self.candidates {
                c.last_sent_ns = None;
            }
        }
        if cfg.control_period_s.is_finite() && cfg.control_period_s > 0.0 {
            self.period_ns = (cfg.control_period_s * 1e9).min(1e9) as u64;
        }
        self.meet().map_err(send_err)?;
        if self.connected {
            // Acknowledged: the layer above polls the acknowledgement next.
            return Ok(());
        }
        let n = self.key.key().seal_wire(cfg.nonce, cfg, &mut self.out);
        let now = crate::rt::now_ns();
        let mut i = 0;
        while i < self.candidates.len() {
            let c = &mut self.candidates[i];
            if c.last_sent_ns.is_some_and(|t| now < t + CONFIG_RESEND_NS) {
                i += 1;
                continue;
            }
            match self.sock.send_to(&self.out[..n], &c.peer) {
                Ok(true) => {
                    c.last_sent_ns = Some(now);
                    self.stats.sent += 1;
                    i += 1;
                }
                // A full queue: try again at the next call (back-pressure is waiting).
                Ok(false) => i += 1,
                // That sender is gone (a replayed hello's address, or a controller that quit).
                Err(e) if gone(&e) || e.raw_os_error() == Some(libc::EPERM) => {
                    self.candidates.swap_remove(i);
                }
                Err(e) => return Err(send_err(e)),
            }
        }
        Ok(())
    }
    fn poll_ack(&mut self) -> Result<Option<ConfigAck>, RecvError> {
        if !self.connected {
            self.meet().map_err(recv_err)?;
            return Ok(self.ack.take());
        }
        let mut last = self.ack.take();
        while let Some(n) = self.sock.try_recv(&mut self.buf).map_err(recv_err)? {
            match n {
                ACK_LEN => match self.key.key().open_wire::<ConfigAck>(Some(self.session), &self.buf[..n]) {
                    Ok((a, _)) => {
                        self.stats.received += 1;
                        last = Some(a);
                    }
                    Err(r) => self.stats.rejected.count(r),
                },
                _ if is_hello(&self.buf[..n]) => {}
                _ => self.stats.foreign += 1,
            }
        }
        Ok(last)
    }
    #[inline]
    fn send_state(&mut self, st: &StateFrame) -> Result<(), SendError> {
        let n = self.key.key().seal_wire(self.run_session, st, &mut self.out);
        // A full queue (the controller is not reading) is waited for up to a
        // control period; a state that still does not fit is not sent, and its
        // sample ends as a miss (issue 20: back-pressure never ends the run).
        if self.sock.send_until(&self.out[..n], crate::rt::now_ns() + self.period_ns).map_err(send_err)? {
            self.stats.sent += 1;
        }
        Ok(())
    }
    #[inline]
    fn recv_command_until(&mut self, deadline_ns: u64) -> Result<Option<CommandFrame>, RecvError> {
        loop {
            match self.sock.recv_until(&mut self.buf, deadline_ns, self.wait).map_err(recv_err)? {
                None => return Ok(None),
                Some(COMMAND_LEN) => match self.key.key().open_wire::<CommandFrame>(Some(self.run_session), &self.buf[..COMMAND_LEN]) {
                    Ok((c, _)) => {
                        self.stats.received += 1;
                        return Ok(Some(c));
                    }
                    Err(r) => self.stats.rejected.count(r),
                },
                // A repeated acknowledgement or hello: part of the protocol, not foreign.
                Some(ACK_LEN) => {}
                Some(n) if is_hello(&self.buf[..n]) => {}
                Some(_) => self.stats.foreign += 1,
            }
        }
    }
    fn peer(&mut self, pid: u32) -> Liveness {
        if self.local_peer && self.connected {
            local_process(pid)
        } else {
            Liveness::Unknown
        }
    }
    fn stats(&self) -> PortStats {
        self.stats
    }
}

/// The controller's end over UDP or a Unix datagram socket.
pub struct DgramController {
    sock: Dgram,
    kind: Kind,
    wait: Wait,
    key: Key,
    fresh: crate::fresh::ControllerFresh,
    last_hello_ns: Option<u64>,
    ack: Option<([u8; ACK_LEN], usize)>,
    buf: [u8; BUF],
    out: [u8; BUF],
    stats: PortStats,
}

impl DgramController {
    /// A socket connected to the plant's address; only frames sealed under
    /// `key` are delivered.
    pub fn connect(kind: Kind, plant: &str, wait: Wait, key: Key) -> Result<Self, OpenError> {
        let sock = Dgram::connect_to(kind, plant).map_err(|e| OpenError::BadAddress(format!("{} `{plant}`: {e}", kind.id())))?;
        Ok(Self {
            sock,
            kind,
            wait,
            key,
            fresh: crate::fresh::ControllerFresh::default(),
            last_hello_ns: None,
            ack: None,
            buf: [0; BUF],
            out: [0; BUF],
            stats: PortStats::default(),
        })
    }
    /// Changes the wake-up mode (to the one the plant's configuration asks for).
    pub fn set_wait(&mut self, w: Wait) {
        self.wait = w;
    }
}

impl ControllerPort for DgramController {
    fn transport(&self) -> &'static str {
        self.kind.id()
    }
    fn wait(&self) -> Wait {
        self.wait
    }
    fn recv_config_until(&mut self, deadline_ns: u64) -> Result<Option<ConfigFrame>, RecvError> {
        if let Some(f) = self.fresh.take_pending() {
            return Ok(Some(f));
        }
        loop {
            let now = crate::rt::now_ns();
            if self.last_hello_ns.is_none_or(|t| now >= t + 20_000_000) {
                match self.sock.send(&self.key.hello()) {
                    // Nobody listening yet, or a full queue: keep trying until the caller's deadline.
                    Err(e) if !gone(&e) && e.kind() != io::ErrorKind::WouldBlock => return Err(RecvError::Transport(e.to_string())),
                    _ => {}
                }
                self.last_hello_ns = Some(now);
            }
            let until = deadline_ns.min(now + 20_000_000);
            match self.sock.recv_until(&mut self.buf, until, Wait::Event) {
                Ok(Some(CONFIG_LEN)) => match self.key.open_wire::<ConfigFrame>(None, &self.buf[..CONFIG_LEN]) {
                    Ok((f, session)) if session == f.nonce => {
                        self.stats.received += 1;
                        self.fresh.configured(&f).map_err(RecvError::Transport)?;
                        return Ok(Some(f));
                    }
                    Ok(_) => self.stats.rejected.count(shared::guard::Reject::Session),
                    Err(r) => self.stats.rejected.count(r),
                },
                Ok(Some(_)) => self.stats.foreign += 1,
                Ok(None) => {}
                Err(e) if gone(&e) => {}
                Err(e) => return Err(RecvError::Transport(e.to_string())),
            }
            if crate::rt::now_ns() >= deadline_ns {
                return Ok(None);
            }
        }
    }
    fn send_ack(&mut self, ack: &ConfigAck) -> Result<(), SendError> {
        let (a, session) = self.fresh.ack(&self.key, ack);
        let mut b = [0u8; ACK_LEN];
        let n = self.key.seal_wire(session, &a, &mut b);
        self.ack = Some((b, n));
        if self.sock.send_until(&b[..n], crate::rt::now_ns() + self.fresh.period_ns()).map_err(send_err)? {
            self.stats.sent += 1;
        }
        Ok(())
    }
    #[inline]
    fn recv_state_until(&mut self, deadline_ns: u64) -> Result<Option<StateFrame>, RecvError> {
        loop {
            match self.sock.recv_until(&mut self.buf, deadline_ns, self.wait).map_err(recv_err)? {
                None => return Ok(None),
                Some(STATE_LEN) => match self.key.open_wire::<StateFrame>(Some(self.fresh.run_session()), &self.buf[..STATE_LEN]) {
                    Ok((s, _)) => {
                        self.stats.received += 1;
                        self.fresh.state_received();
                        return Ok(Some(s));
                    }
                    Err(r) => self.stats.rejected.count(r),
                },
                Some(CONFIG_LEN) => match self.key.open_wire::<ConfigFrame>(None, &self.buf[..CONFIG_LEN]) {
                    Ok((f, s)) if s == f.nonce => match self.fresh.again(f) {
                        // The plant missed the acknowledgement and repeated its configuration.
                        crate::fresh::Again::Same => {
                            if let Some((a, n)) = self.ack {
                                let _ = self.sock.send_until(&a[..n], crate::rt::now_ns() + self.fresh.period_ns());
                            }
                        }
                        crate::fresh::Again::Newer => return Err(crate::fresh::superseded()),
                        crate::fresh::Again::Stale => self.stats.rejected.count(shared::guard::Reject::Session),
                    },
                    Ok(_) => self.stats.rejected.count(shared::guard::Reject::Session),
                    Err(r) => self.stats.rejected.count(r),
                },
                Some(_) => self.stats.foreign += 1,
            }
        }
    }
    #[inline]
    fn send_command(&mut self, cmd: &CommandFrame) -> Result<(), SendError> {
        let n = self.key.seal_wire(self.fresh.run_session(), cmd, &mut self.out);
        if self.sock.send_until(&self.out[..n], crate::rt::now_ns() + self.fresh.period_ns()).map_err(send_err)? {
            self.stats.sent += 1;
        }
        Ok(())
    }
    fn peer(&mut self) -> Liveness {
        Liveness::Unknown
    }
    fn stats(&self) -> PortStats {
        self.stats
    }
}
