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

/// The plant's end over UDP or a Unix datagram socket.
pub struct DgramPlant {
    sock: Dgram,
    kind: Kind,
    addr: String,
    wait: Wait,
    key: RunKey,
    session: u64,
    connected: bool,
    local_peer: bool,
    buf: [u8; BUF],
    out: [u8; BUF],
    stats: PortStats,
}

impl DgramPlant {
    /// Binds `addr` (UDP `HOST:PORT`, port 0 for an ephemeral one; Unix: a
    /// path or `@abstract-name`), with a fresh run key handed over in the
    /// private root (`connect_args` carries `--key-file`).
    pub fn bind(kind: Kind, addr: &str, wait: Wait) -> Result<Self, OpenError> {
        let name = format!("{}-{}-{:x}", kind.id(), std::process::id(), crate::rt::now_ns());
        let key = RunKey::generate(&name).map_err(OpenError::Transport)?;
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
            connected: false,
            local_peer: kind == Kind::Uds,
            buf: [0; BUF],
            out: [0; BUF],
            stats: PortStats::default(),
        })
    }
    /// The run key.
    pub fn run_key(&self) -> &RunKey {
        &self.key
    }
    /// The address the controller must `--connect` to.
    pub fn addr(&self) -> &str {
        &self.addr
    }
    /// True once the controller's hello has been seen.
    pub fn connected(&self) -> bool {
        self.connected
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
        let mut v = vec!["--connect".into(), self.addr.clone()];
        v.extend(self.key.args());
        v
    }
    fn send_config(&mut self, cfg: &ConfigFrame) -> Result<(), SendError> {
        self.session = cfg.nonce;
        if !self.connected {
            // Learn the controller's address from its hello (only a holder of the key can say it).
            while let Some((n, from)) = self.sock.recv_from_peer(&mut self.buf).map_err(send_err)? {
                if n == HELLO_LEN {
                    if let Err(r) = self.key.key().open_hello(&self.buf[..n]) {
                        self.stats.rejected.count(r);
                        continue;
                    }
                    self.sock.connect_peer(&from).map_err(send_err)?;
                    self.local_peer = match &from {
                        crate::sock::Peer::Udp(a) => a.ip().is_loopback(),
                        crate::sock::Peer::Uds(_) => true,
                    };
                    self.connected = true;
                    break;
                }
                self.stats.foreign += 1;
            }
            if !self.connected {
                return Ok(());
            }
        }
        let n = self.key.key().seal_wire(cfg.nonce, cfg, &mut self.out);
        self.sock.send(&self.out[..n]).map_err(send_err)?;
        self.stats.sent += 1;
        Ok(())
    }
    fn poll_ack(&mut self) -> Result<Option<ConfigAck>, RecvError> {
        if !self.connected {
            return Ok(None);
        }
        let mut last = None;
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
        let n = self.key.key().seal_wire(self.session, st, &mut self.out);
        self.sock.send(&self.out[..n]).map_err(send_err)?;
        self.stats.sent += 1;
        Ok(())
    }
    #[inline]
    fn recv_command_until(&mut self, deadline_ns: u64) -> Result<Option<CommandFrame>, RecvError> {
        loop {
            match self.sock.recv_until(&mut self.buf, deadline_ns, self.wait).map_err(recv_err)? {
                None => return Ok(None),
                Some(COMMAND_LEN) => match self.key.key().open_wire::<CommandFrame>(Some(self.session), &self.buf[..COMMAND_LEN]) {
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
        if self.local_peer {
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
    session: Option<u64>,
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
        Ok(Self { sock, kind, wait, key, session: None, last_hello_ns: None, ack: None, buf: [0; BUF], out: [0; BUF], stats: PortStats::default() })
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
        loop {
            let now = crate::rt::now_ns();
            if self.last_hello_ns.is_none_or(|t| now >= t + 20_000_000) {
                match self.sock.send(&self.key.hello()) {
                    // Nobody listening yet: keep trying until the caller's deadline.
                    Err(e) if !gone(&e) => return Err(RecvError::Transport(e.to_string())),
                    _ => {}
                }
                self.last_hello_ns = Some(now);
            }
            let until = deadline_ns.min(now + 20_000_000);
            match self.sock.recv_until(&mut self.buf, until, Wait::Event) {
                Ok(Some(CONFIG_LEN)) => match self.key.open_wire::<ConfigFrame>(None, &self.buf[..CONFIG_LEN]) {
                    Ok((f, session)) if session == f.nonce => {
                        self.stats.received += 1;
                        self.session = Some(session);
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
        let mut b = [0u8; ACK_LEN];
        let n = self.key.seal_wire(self.session.unwrap_or(ack.nonce), ack, &mut b);
        self.sock.send(&b[..n]).map_err(send_err)?;
        self.ack = Some((b, n));
        self.stats.sent += 1;
        Ok(())
    }
    #[inline]
    fn recv_state_until(&mut self, deadline_ns: u64) -> Result<Option<StateFrame>, RecvError> {
        loop {
            match self.sock.recv_until(&mut self.buf, deadline_ns, self.wait).map_err(recv_err)? {
                None => return Ok(None),
                Some(STATE_LEN) => match self.key.open_wire::<StateFrame>(Some(self.session.unwrap_or(0)), &self.buf[..STATE_LEN]) {
                    Ok((s, _)) => {
                        self.stats.received += 1;
                        return Ok(Some(s));
                    }
                    Err(r) => self.stats.rejected.count(r),
                },
                // The plant missed the acknowledgement and repeated its configuration.
                Some(CONFIG_LEN) => {
                    if let Some((a, n)) = self.ack {
                        self.sock.send(&a[..n]).map_err(|e| recv_err(io::Error::new(e.kind(), e.to_string())))?;
                    }
                }
                Some(_) => self.stats.foreign += 1,
            }
        }
    }
    #[inline]
    fn send_command(&mut self, cmd: &CommandFrame) -> Result<(), SendError> {
        let n = self.key.seal_wire(self.session.unwrap_or(0), cmd, &mut self.out);
        self.sock.send(&self.out[..n]).map_err(send_err)?;
        self.stats.sent += 1;
        Ok(())
    }
    fn peer(&mut self) -> Liveness {
        Liveness::Unknown
    }
    fn stats(&self) -> PortStats {
        self.stats
    }
}
