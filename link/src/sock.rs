//! Datagram sockets carrying the same frames as the iceoryx2 services,
//! byte-encoded ([`StateFrame::to_bytes`](shared::frame::StateFrame::to_bytes),
//! …): UDP over loopback and Unix domain datagram sockets, std only (feature
//! `ipc`). They are the baselines of `plant-sim jitter` and the transport of
//! `controller run --transport udp|uds`.
//!
//! ## Protocol
//! Every message is one datagram; its kind is its length
//! ([`HELLO`] 8 B, `ConfigFrame` [`CONFIG_BYTES`](shared::frame::CONFIG_BYTES),
//! `ConfigAck` [`ACK_BYTES`](shared::frame::ACK_BYTES), `StateFrame`
//! [`STATE_BYTES`](shared::frame::STATE_BYTES), `CommandFrame`
//! [`COMMAND_BYTES`](shared::frame::COMMAND_BYTES)).
//!
//! 1. The plant binds an address ([`Dgram::bind`]) and gives it to the
//!    controller (`--connect`).
//! 2. The controller binds its own, connects to the plant's
//!    ([`Dgram::connect_to`]) and sends [`HELLO`] until a configuration
//!    frame arrives; the plant learns the controller's address from the
//!    hello and connects back ([`Dgram::recv_from_peer`], [`Dgram::connect_peer`]).
//! 3. Configuration → acknowledgement, then state → command, as over iceoryx2.
//!
//! ## Addresses
//! UDP: `HOST:PORT` (the plant binds `127.0.0.1:0`, an ephemeral port).
//! Unix: a path, or `@name` for a Linux abstract-namespace socket (no file,
//! nothing left behind by a crash); the plant uses `@odin-ftc/<run>/plant`.

use crate::ipc::Wait;
use std::io;
use std::net::{SocketAddr as InetAddr, UdpSocket};
use std::os::fd::{AsRawFd, RawFd};
use std::os::unix::net::{SocketAddr as UnixAddr, UnixDatagram};

/// The controller's first datagram, repeated until its configuration arrives.
pub const HELLO: [u8; 8] = *b"ODINHELO";

/// Which socket family.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// UDP (loopback when both ends are on one machine).
    Udp,
    /// Unix domain datagram socket.
    Uds,
}

impl Kind {
    /// Parses `udp` | `uds`.
    pub fn from_id(s: &str) -> Option<Self> {
        match s {
            "udp" => Some(Kind::Udp),
            "uds" => Some(Kind::Uds),
            _ => None,
        }
    }
    /// The id.
    pub fn id(self) -> &'static str {
        match self {
            Kind::Udp => "udp",
            Kind::Uds => "uds",
        }
    }
}

/// A peer's address, as learnt from its first datagram.
#[derive(Clone, Debug)]
pub enum Peer {
    /// A UDP peer.
    Udp(InetAddr),
    /// A Unix-socket peer.
    Uds(UnixAddr),
}

impl Peer {
    /// The same address (Unix addresses compare by path or abstract name;
    /// unnamed ones never equal each other).
    pub fn same(&self, o: &Peer) -> bool {
        use std::os::linux::net::SocketAddrExt;
        match (self, o) {
            (Peer::Udp(a), Peer::Udp(b)) => a == b,
            (Peer::Uds(a), Peer::Uds(b)) => match (a.as_pathname(), b.as_pathname()) {
                (Some(x), Some(y)) => x == y,
                (None, None) => a.as_abstract_name().is_some() && a.as_abstract_name() == b.as_abstract_name(),
                _ => false,
            },
            _ => false,
        }
    }
}

/// A datagram socket of either family.
#[derive(Debug)]
pub enum Dgram {
    /// UDP.
    Udp(UdpSocket),
    /// Unix domain.
    Uds(UnixDatagram),
}

fn unix_addr(s: &str) -> io::Result<UnixAddr> {
    match s.strip_prefix('@') {
        Some(name) => {
            use std::os::linux::net::SocketAddrExt;
            UnixAddr::from_abstract_name(name.as_bytes())
        }
        None => UnixAddr::from_pathname(s),
    }
}

impl Dgram {
    /// Binds `addr` (UDP `HOST:PORT`, Unix path or `@abstract`), non-blocking.
    /// Returns the socket and the address to give the peer.
    pub fn bind(kind: Kind, addr: &str) -> io::Result<(Self, String)> {
        let (s, a) = match kind {
            Kind::Udp => {
                let s = UdpSocket::bind(addr)?;
                let a = s.local_addr()?.to_string();
                (Dgram::Udp(s), a)
            }
            Kind::Uds => (Dgram::Uds(UnixDatagram::bind_addr(&unix_addr(addr)?)?), addr.to_string()),
        };
        s.set_nonblocking(true)?;
        Ok((s, a))
    }

    /// The controller's socket: binds its own address (UDP: an ephemeral port
    /// on the interface that reaches `plant`; Unix: `plant` + `.ctrl-<pid>`),
    /// connects to the plant's, non-blocking.
    pub fn connect_to(kind: Kind, plant: &str) -> io::Result<Self> {
        let s = match kind {
            Kind::Udp => {
                let target: InetAddr = plant.parse().map_err(|e| io::Error::new(io::ErrorKind::InvalidInput, format!("`{plant}`: {e}")))?;
                let local = if target.is_ipv4() { "0.0.0.0:0" } else { "[::]:0" };
                let s = UdpSocket::bind(local)?;
                s.connect(target)?;
                Dgram::Udp(s)
            }
            Kind::Uds => {
                let own = format!("{plant}.ctrl-{}", std::process::id());
                let s = UnixDatagram::bind_addr(&unix_addr(&own)?)?;
                s.connect_addr(&unix_addr(plant)?)?;
                Dgram::Uds(s)
            }
        };
        s.set_nonblocking(true)?;
        Ok(s)
    }

    fn set_nonblocking(&self, on: bool) -> io::Result<()> {
        match self {
            Dgram::Udp(s) => s.set_nonblocking(on),
            Dgram::Uds(s) => s.set_nonblocking(on),
        }
    }

    /// The file descriptor (for `ppoll`).
    pub fn fd(&self) -> RawFd {
        match self {
            Dgram::Udp(s) => s.as_raw_fd(),
            Dgram::Uds(s) => s.as_raw_fd(),
        }
    }

    /// Sends one datagram to the connected peer.
    #[inline]
    pub fn send(&self, b: &[u8]) -> io::Result<()> {
        let n = match self {
            Dgram::Udp(s) => s.send(b)?,
            Dgram::Uds(s) => s.send(b)?,
        };
        if n != b.len() {
            return Err(io::Error::new(io::ErrorKind::WriteZero, format!("short datagram: {n} of {} bytes", b.len())));
        }
        Ok(())
    }

    /// [`Dgram::send`], waiting while the peer's queue is full (issue 20:
    /// back-pressure is waiting, never an error) until `deadline_ns`.
    /// `Ok(false)`: still full at the deadline (nothing sent).
    #[inline]
    pub fn send_until(&self, b: &[u8], deadline_ns: u64) -> io::Result<bool> {
        loop {
            match self.send(b) {
                Ok(()) => return Ok(true),
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                    let now = crate::rt::now_ns();
                    if now >= deadline_ns {
                        return Ok(false);
                    }
                    crate::rt::wait_writable(self.fd(), core::time::Duration::from_nanos((deadline_ns - now).min(1_000_000)));
                }
                Err(e) => return Err(e),
            }
        }
    }

    /// Sends one datagram to `p` (an unconnected socket); a full queue is `Ok(false)`.
    pub fn send_to(&self, b: &[u8], p: &Peer) -> io::Result<bool> {
        let r = match (self, p) {
            (Dgram::Udp(s), Peer::Udp(a)) => s.send_to(b, a),
            (Dgram::Uds(s), Peer::Uds(a)) => s.send_to_addr(b, a),
            _ => return Err(io::Error::new(io::ErrorKind::InvalidInput, "peer address of the other socket family")),
        };
        match r {
            Ok(_) => Ok(true),
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => Ok(false),
            Err(e) => Err(e),
        }
    }

    /// One datagram if there is one (non-blocking).
    #[inline]
    pub fn try_recv(&self, buf: &mut [u8]) -> io::Result<Option<usize>> {
        let r = match self {
            Dgram::Udp(s) => s.recv(buf),
            Dgram::Uds(s) => s.recv(buf),
        };
        match r {
            Ok(n) => Ok(Some(n)),
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => Ok(None),
            Err(e) => Err(e),
        }
    }

    /// One datagram and who sent it (non-blocking; for the handshake).
    pub fn recv_from_peer(&self, buf: &mut [u8]) -> io::Result<Option<(usize, Peer)>> {
        let r = match self {
            Dgram::Udp(s) => s.recv_from(buf).map(|(n, a)| (n, Peer::Udp(a))),
            Dgram::Uds(s) => s.recv_from(buf).map(|(n, a)| (n, Peer::Uds(a))),
        };
        match r {
            Ok(x) => Ok(Some(x)),
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => Ok(None),
            Err(e) => Err(e),
        }
    }

    /// Connects to the peer a datagram came from (the plant, after the hello).
    pub fn connect_peer(&self, p: &Peer) -> io::Result<()> {
        match (self, p) {
            (Dgram::Udp(s), Peer::Udp(a)) => s.connect(a),
            (Dgram::Uds(s), Peer::Uds(a)) => s.connect_addr(a),
            _ => Err(io::Error::new(io::ErrorKind::InvalidInput, "peer address of the other socket family")),
        }
    }

    /// Waits for a datagram until the absolute monotonic time `deadline_ns`:
    /// event mode sleeps in `ppoll` (ns timeout, unlike `SO_RCVTIMEO`, which
    /// is jiffy-granular), busy mode spins on the non-blocking socket.
    #[inline]
    pub fn recv_until(&self, buf: &mut [u8], deadline_ns: u64, wait: Wait) -> io::Result<Option<usize>> {
        loop {
            if let Some(n) = self.try_recv(buf)? {
                return Ok(Some(n));
            }
            let now = crate::rt::now_ns();
            if now >= deadline_ns {
                return Ok(None);
            }
            match wait {
                Wait::Busy => core::hint::spin_loop(),
                Wait::Event => {
                    crate::rt::wait_readable(self.fd(), core::time::Duration::from_nanos(deadline_ns - now));
                }
            }
        }
    }
}
