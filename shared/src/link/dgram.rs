//! The link over datagram sockets — UDP and Unix domain — for both ends:
//! [`DgramPlant`] and [`DgramController`]. The frames travel byte-encoded
//! ([`crate::frame`]'s `to_bytes`, little-endian, field by field), one frame
//! per datagram; a datagram's kind is its length.
//!
//! | datagram | bytes | direction |
//! |---|---|---|
//! | hello (`ODINHELO`) | 8 | controller → plant, every 20 ms until the configuration arrives |
//! | `ConfigFrame` | [`CONFIG_BYTES`] | plant → controller, repeated until acknowledged |
//! | `ConfigAck` | [`ACK_BYTES`] | controller → plant (again for each repeated configuration) |
//! | `StateFrame` | [`STATE_BYTES`] | plant → controller |
//! | `CommandFrame` | [`COMMAND_BYTES`] | controller → plant |
//!
//! The plant binds first and learns the controller's address from its hello,
//! then connects the socket to it (a connected socket receives only from its
//! peer; datagrams from anyone else never reach the plant's loop). Any other
//! length is dropped and counted as foreign.
//!
//! Liveness: a connected socket whose peer has closed reports
//! `ECONNREFUSED` on the next send or receive ([`RecvError::PeerGone`]).
//! When the peer is on this machine (Unix sockets, UDP over loopback) its
//! process is watched through `/proc` as well.

use super::{local_process, ControllerPort, Liveness, OpenError, PlantPort, PortStats, RecvError, SendError, Wait};
use crate::frame::{CommandFrame, ConfigAck, ConfigFrame, StateFrame, ACK_BYTES, COMMAND_BYTES, CONFIG_BYTES, STATE_BYTES};
use crate::sock::{Dgram, Kind, HELLO};
use std::io;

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
    connected: bool,
    local_peer: bool,
    buf: [u8; BUF],
    stats: PortStats,
}

impl DgramPlant {
    /// Binds `addr` (UDP `HOST:PORT`, port 0 for an ephemeral one; Unix: a
    /// path or `@abstract-name`).
    pub fn bind(kind: Kind, addr: &str, wait: Wait) -> Result<Self, OpenError> {
        let (sock, addr) = Dgram::bind(kind, addr).map_err(|e| OpenError::Transport(format!("{} bind {addr}: {e}", kind.id())))?;
        Ok(Self { sock, kind, addr, wait, connected: false, local_peer: kind == Kind::Uds, buf: [0; BUF], stats: PortStats::default() })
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
        vec!["--connect".into(), self.addr.clone()]
    }
    fn send_config(&mut self, cfg: &ConfigFrame) -> Result<(), SendError> {
        if !self.connected {
            // Learn the controller's address from its hello.
            while let Some((n, from)) = self.sock.recv_from_peer(&mut self.buf).map_err(send_err)? {
                if n == HELLO.len() && self.buf[..n] == HELLO {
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
        self.sock.send(&cfg.to_bytes()).map_err(send_err)?;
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
                ACK_BYTES => {
                    self.stats.received += 1;
                    last = Some(ConfigAck::from_bytes(self.buf[..ACK_BYTES].try_into().expect("length checked")));
                }
                8 if self.buf[..8] == HELLO => {}
                _ => self.stats.foreign += 1,
            }
        }
        Ok(last)
    }
    #[inline]
    fn send_state(&mut self, st: &StateFrame) -> Result<(), SendError> {
        self.sock.send(&st.to_bytes()).map_err(send_err)?;
        self.stats.sent += 1;
        Ok(())
    }
    #[inline]
    fn recv_command_until(&mut self, deadline_ns: u64) -> Result<Option<CommandFrame>, RecvError> {
        loop {
            match self.sock.recv_until(&mut self.buf, deadline_ns, self.wait).map_err(recv_err)? {
                None => return Ok(None),
                Some(COMMAND_BYTES) => {
                    self.stats.received += 1;
                    return Ok(Some(CommandFrame::from_bytes(self.buf[..COMMAND_BYTES].try_into().expect("length checked"))));
                }
                // A repeated acknowledgement or hello: part of the protocol, not foreign.
                Some(ACK_BYTES) => {}
                Some(8) if self.buf[..8] == HELLO => {}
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
    last_hello_ns: Option<u64>,
    ack: Option<[u8; ACK_BYTES]>,
    buf: [u8; BUF],
    stats: PortStats,
}

impl DgramController {
    /// A socket connected to the plant's address.
    pub fn connect(kind: Kind, plant: &str, wait: Wait) -> Result<Self, OpenError> {
        let sock = Dgram::connect_to(kind, plant).map_err(|e| OpenError::BadAddress(format!("{} `{plant}`: {e}", kind.id())))?;
        Ok(Self { sock, kind, wait, last_hello_ns: None, ack: None, buf: [0; BUF], stats: PortStats::default() })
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
                match self.sock.send(&HELLO) {
                    // Nobody listening yet: keep trying until the caller's deadline.
                    Err(e) if !gone(&e) => return Err(RecvError::Transport(e.to_string())),
                    _ => {}
                }
                self.last_hello_ns = Some(now);
            }
            let until = deadline_ns.min(now + 20_000_000);
            match self.sock.recv_until(&mut self.buf, until, Wait::Event) {
                Ok(Some(CONFIG_BYTES)) => {
                    self.stats.received += 1;
                    return Ok(Some(ConfigFrame::from_bytes(self.buf[..CONFIG_BYTES].try_into().expect("length checked"))));
                }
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
        let b = ack.to_bytes();
        self.sock.send(&b).map_err(send_err)?;
        self.ack = Some(b);
        self.stats.sent += 1;
        Ok(())
    }
    #[inline]
    fn recv_state_until(&mut self, deadline_ns: u64) -> Result<Option<StateFrame>, RecvError> {
        loop {
            match self.sock.recv_until(&mut self.buf, deadline_ns, self.wait).map_err(recv_err)? {
                None => return Ok(None),
                Some(STATE_BYTES) => {
                    self.stats.received += 1;
                    return Ok(Some(StateFrame::from_bytes(self.buf[..STATE_BYTES].try_into().expect("length checked"))));
                }
                // The plant missed the acknowledgement and repeated its configuration.
                Some(CONFIG_BYTES) => {
                    if let Some(a) = self.ack {
                        self.sock.send(&a).map_err(|e| recv_err(io::Error::new(e.kind(), e.to_string())))?;
                    }
                }
                Some(_) => self.stats.foreign += 1,
            }
        }
    }
    #[inline]
    fn send_command(&mut self, cmd: &CommandFrame) -> Result<(), SendError> {
        self.sock.send(&cmd.to_bytes()).map_err(send_err)?;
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
