//! The serial transport: the plant's end of a byte stream to a controller
//! board (QEMU's chardev socket, a pty, `/dev/ttyUSB0` through the
//! `serialport` crate in `plant-sim`), speaking [`crate::serial`]'s wire
//! protocol (COBS + CRC-32, versioned, numbered frames).
//!
//! Any stream that is [`Read`] + [`Write`] + [`AsRawFd`] works; waits are
//! `ppoll` on the descriptor with the absolute deadline of the contract
//! (`busy` polls with a zero timeout instead of sleeping). A damaged, foreign
//! or duplicated frame is dropped and counted (in [`PortStats::foreign`], by
//! kind in [`SerialPlantPort::rx_stats`]); end of file or `EIO` on the line
//! (QEMU exited, the pty's other side closed, the USB device left) is
//! [`RecvError::PeerGone`].
//!
//! Fault injection for tests ([`Injection`]): the port can flip a byte,
//! drop, truncate, or precede with garbage the frame of chosen state
//! samples, so the controller's own counters (its `Stats` answer) can be
//! checked against what was injected.

use super::{Liveness, PlantPort, PortStats, RecvError, SendError, Wait};
use crate::frame::{CommandFrame, ConfigAck, ConfigFrame, StateFrame};
use crate::serial::{self as wire, Ack, Msg, Rx, RxStats, Tx, MAX_PAYLOAD, MAX_WIRE};
use std::io::{ErrorKind, Read, Write};
use std::os::fd::AsRawFd;

/// Line faults to inject on the states sent (by state sample `seq`).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Injection {
    /// Flip one byte of the frame (a data byte, before COBS: the CRC must catch it).
    pub flip: Vec<u64>,
    /// Do not send the frame at all (it still takes its frame number).
    pub drop: Vec<u64>,
    /// Send only the first half of the frame, then the delimiter.
    pub truncate: Vec<u64>,
    /// Send a burst of line noise between the previous frame and this one.
    pub garbage: Vec<u64>,
}

impl Injection {
    /// Nothing injected.
    pub fn is_empty(&self) -> bool {
        self.flip.is_empty() && self.drop.is_empty() && self.truncate.is_empty() && self.garbage.is_empty()
    }
}

/// What the controller board said about itself in its acknowledgement.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BoardInfo {
    /// Frequency of its step clock (Hz).
    pub tick_hz: u32,
    /// Instructions of its calibration loop.
    pub calib_insns: u32,
    /// Step-clock ticks of that loop.
    pub calib_ticks: u32,
}

impl BoardInfo {
    /// Instructions per step-clock tick (None without a calibration).
    pub fn insns_per_tick(&self) -> Option<f64> {
        (self.calib_ticks > 0).then(|| self.calib_insns as f64 / self.calib_ticks as f64)
    }
}

/// The plant's end of a serial link.
pub struct SerialPlantPort<S: Read + Write + AsRawFd> {
    io: S,
    wait: Wait,
    rx: Rx,
    tx: Tx,
    buf: Box<[u8; 4096]>,
    pos: usize,
    len: usize,
    stats: PortStats,
    ack: Option<ConfigAck>,
    /// The controller's process on this machine (QEMU), for liveness; 0 = a board.
    pub local_pid: u32,
    /// From the last acknowledgement.
    pub board: BoardInfo,
    /// Step-clock ticks and CYCCNT delta of the last command received.
    pub last_ticks: (u32, u32),
    /// The controller's receive counters, from its last `Stats` answer.
    pub peer_rx: Option<RxStats>,
    /// Faults to inject.
    pub inject: Injection,
    /// Bytes written and read.
    pub bytes: (u64, u64),
    out: Box<[u8; MAX_WIRE]>,
}

impl<S: Read + Write + AsRawFd> SerialPlantPort<S> {
    /// A port on an open stream (the stream may be blocking: reads happen only after `ppoll` says so).
    pub fn new(io: S, wait: Wait) -> Self {
        SerialPlantPort {
            io,
            wait,
            rx: Rx::new(),
            tx: Tx::default(),
            buf: Box::new([0; 4096]),
            pos: 0,
            len: 0,
            stats: PortStats::default(),
            ack: None,
            local_pid: 0,
            board: BoardInfo::default(),
            last_ticks: (0, 0),
            peer_rx: None,
            inject: Injection::default(),
            bytes: (0, 0),
            out: Box::new([0; MAX_WIRE]),
        }
    }

    /// The plant's receive counters, by fault kind.
    pub fn rx_stats(&self) -> RxStats {
        self.rx.stats
    }

    /// The stream.
    pub fn get_mut(&mut self) -> &mut S {
        &mut self.io
    }

    fn write(&mut self, bytes_from: usize, n: usize) -> Result<(), SendError> {
        let b = &self.out[bytes_from..bytes_from + n];
        match self.io.write_all(b).and_then(|_| self.io.flush()) {
            Ok(()) => {
                self.bytes.0 += n as u64;
                Ok(())
            }
            Err(e) if io_err_ref(&e) => Err(SendError::PeerGone(format!("serial line: {e}"))),
            Err(e) => Err(SendError::Transport(format!("serial line: {e}"))),
        }
    }

    fn send(&mut self, m: &Msg) -> Result<(), SendError> {
        let n = self.tx.encode(m, &mut self.out);
        self.stats.sent += 1;
        self.write(0, n)
    }

    fn send_state_injected(&mut self, st: &StateFrame) -> Result<(), SendError> {
        let k = st.seq;
        if self.inject.garbage.contains(&k) {
            self.out[..14].copy_from_slice(b"\0AT+GARBAGE\r\n\0");
            self.write(0, 14)?;
        }
        let m = Msg::State(*st);
        if self.inject.drop.contains(&k) {
            self.tx.next_seq = self.tx.next_seq.wrapping_add(1);
            self.stats.sent += 1;
            return Ok(());
        }
        if self.inject.flip.contains(&k) {
            let mut p = [0u8; MAX_PAYLOAD];
            let n = wire::payload(&m, self.tx.next_seq, &mut p);
            self.tx.next_seq = self.tx.next_seq.wrapping_add(1);
            p[wire::HEADER_BYTES + 20] ^= 0x10; // a byte of η
            let w = wire::frame_payload(&p[..n], &mut self.out);
            self.stats.sent += 1;
            return self.write(0, w);
        }
        let n = self.tx.encode(&m, &mut self.out);
        self.stats.sent += 1;
        if self.inject.truncate.contains(&k) {
            let h = n / 2;
            self.out[h] = 0;
            return self.write(0, h + 1);
        }
        self.write(0, n)
    }

    /// Waits until a frame is decoded or `deadline_ns` passes.
    fn next_msg(&mut self, deadline_ns: u64) -> Result<Option<Msg>, RecvError> {
        loop {
            while self.pos < self.len {
                let b = self.buf[self.pos];
                self.pos += 1;
                match self.rx.push(b) {
                    Some(Ok((_, m))) => {
                        self.stats.received += 1;
                        return Ok(Some(m));
                    }
                    Some(Err(_)) => self.stats.foreign += 1,
                    None => {}
                }
            }
            let now = crate::rt::now_ns();
            let wait_ns = match self.wait {
                Wait::Busy => 0,
                Wait::Event => deadline_ns.saturating_sub(now),
            };
            if !poll_in(self.io.as_raw_fd(), wait_ns)? {
                if crate::rt::now_ns() >= deadline_ns {
                    return Ok(None);
                }
                continue;
            }
            match self.io.read(&mut self.buf[..]) {
                Ok(0) => return Err(RecvError::PeerGone("serial line closed (end of file)".into())),
                Ok(n) => {
                    self.bytes.1 += n as u64;
                    self.pos = 0;
                    self.len = n;
                }
                Err(e) if e.kind() == ErrorKind::Interrupted || e.kind() == ErrorKind::WouldBlock => {}
                Err(e) if io_err_ref(&e) => {
                    return Err(RecvError::PeerGone(format!("serial line: {e}")));
                }
                Err(e) => return Err(RecvError::Transport(format!("serial line: {e}"))),
            }
        }
    }

    fn take(&mut self, m: Msg) -> Option<CommandFrame> {
        match m {
            Msg::Command(c) => {
                self.last_ticks = (c.ticks, c.cycles);
                let mut f = c.to_frame();
                if self.board.tick_hz > 0 {
                    f.compute_ns = (c.ticks as u64 * 1_000_000_000) / self.board.tick_hz as u64;
                }
                Some(f)
            }
            Msg::Ack(a) => {
                self.note_ack(&a);
                None
            }
            Msg::Stats(s) => {
                self.peer_rx = Some(s);
                None
            }
            _ => {
                self.stats.foreign += 1;
                None
            }
        }
    }

    fn note_ack(&mut self, a: &Ack) {
        self.board = BoardInfo { tick_hz: a.tick_hz, calib_insns: a.calib_insns, calib_ticks: a.calib_ticks };
        self.ack = Some(ConfigAck::new(a.accepted, a.nonce, self.local_pid as u64, a.reason_str()));
    }

    /// Asks the controller for its receive counters and waits for them until `deadline_ns`.
    pub fn request_peer_stats(&mut self, deadline_ns: u64) -> Result<Option<RxStats>, RecvError> {
        self.send(&Msg::StatsRequest).map_err(|e| RecvError::Transport(e.to_string()))?;
        while let Some(m) = self.next_msg(deadline_ns)? {
            if let Msg::Stats(s) = m {
                self.peer_rx = Some(s);
                return Ok(Some(s));
            }
            let _ = self.take(m);
        }
        Ok(None)
    }
}

fn io_err_ref(e: &std::io::Error) -> bool {
    matches!(e.kind(), ErrorKind::BrokenPipe | ErrorKind::ConnectionReset | ErrorKind::ConnectionAborted | ErrorKind::UnexpectedEof)
        || e.raw_os_error() == Some(libc::EIO)
        || e.raw_os_error() == Some(libc::ENXIO)
}

/// `ppoll` for input (or hang-up) on `fd` for at most `ns`; true when a read will not block.
#[allow(unsafe_code)] // one ppoll call
fn poll_in(fd: i32, ns: u64) -> Result<bool, RecvError> {
    let mut p = libc::pollfd { fd, events: libc::POLLIN, revents: 0 };
    let ts = libc::timespec { tv_sec: (ns / 1_000_000_000) as libc::time_t, tv_nsec: (ns % 1_000_000_000) as libc::c_long };
    // SAFETY: one valid pollfd and a valid timespec, no signal mask.
    let r = unsafe { libc::ppoll(&mut p, 1, &ts, std::ptr::null()) };
    if r < 0 {
        let e = std::io::Error::last_os_error();
        if e.kind() == ErrorKind::Interrupted {
            return Ok(false);
        }
        return Err(RecvError::Transport(format!("ppoll: {e}")));
    }
    if r > 0 && p.revents & libc::POLLNVAL != 0 {
        return Err(RecvError::Transport("ppoll: descriptor not open".into()));
    }
    Ok(r > 0)
}

impl<S: Read + Write + AsRawFd> PlantPort for SerialPlantPort<S> {
    fn transport(&self) -> &'static str {
        "serial"
    }
    fn wait(&self) -> Wait {
        self.wait
    }
    fn connect_args(&self) -> Vec<String> {
        Vec::new()
    }
    fn send_config(&mut self, cfg: &ConfigFrame) -> Result<(), SendError> {
        self.send(&Msg::Config(*cfg))
    }
    fn poll_ack(&mut self) -> Result<Option<ConfigAck>, RecvError> {
        while self.ack.is_none() {
            match self.next_msg(0)? {
                Some(m) => {
                    let _ = self.take(m);
                }
                None => break,
            }
        }
        Ok(self.ack.take())
    }
    fn send_state(&mut self, st: &StateFrame) -> Result<(), SendError> {
        if self.inject.is_empty() {
            self.send(&Msg::State(*st))
        } else {
            self.send_state_injected(st)
        }
    }
    fn recv_command_until(&mut self, deadline_ns: u64) -> Result<Option<CommandFrame>, RecvError> {
        loop {
            match self.next_msg(deadline_ns)? {
                None => return Ok(None),
                Some(m) => {
                    if let Some(c) = self.take(m) {
                        return Ok(Some(c));
                    }
                }
            }
        }
    }
    fn peer(&mut self, _pid: u32) -> Liveness {
        super::local_process(self.local_pid)
    }
    fn stats(&self) -> PortStats {
        self.stats
    }
}
