//! The serial transport: the plant's end of a byte stream to a controller
//! board (QEMU's chardev socket, a pty, `/dev/ttyUSB0` through the
//! `serialport` crate in `plant-sim`), speaking [`shared::serial`]'s wire
//! protocol (COBS + CRC-32, versioned, numbered frames, each sealed with the
//! run's session nonce and a SipHash-2-4 tag under the run key).
//!
//! The port seals the configuration and every state under the run key in
//! the configuration's session and verifies every frame the board sends: a
//! frame whose tag does not verify (or of another session) is dropped and
//! counted in [`PortStats::rejected`] (`mac`, `session`: the JSON's
//! `foreign_by_kind`) and in [`SerialPlantPort::rx_stats`]. The one
//! unauthenticated frame it looks at is a *refusing* acknowledgement (a
//! board without the key says why it cannot take the configuration): it ends
//! the handshake as a refusal whose reason starts `unauthenticated:`, and can
//! never be taken as an acceptance.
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

use crate::{Liveness, PlantPort, PortStats, RecvError, SendError, Wait};
use shared::auth::Key;
use shared::frame::{CommandFrame, ConfigAck, ConfigFrame, StateFrame};
use shared::guard::Reject;
use shared::serial::{self as wire, Ack, Fault, Kind, Msg, Rx, RxStats, Tx, MAX_PAYLOAD, MAX_WIRE};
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
    /// Send the configuration with a wrong checksum (the board must refuse it).
    pub bad_config: bool,
    /// Seal the frame under another key (a forger without the run key; the board must count `mac`, never answer).
    pub forge: Vec<u64>,
    /// Flip a byte of the frame's tag and make its CRC right again (`mac`, not `crc`).
    pub flip_tag: Vec<u64>,
    /// QEMU: start the firmware with its key store empty (no key provisioned).
    pub no_keystore: bool,
    /// QEMU: provision the firmware with another key than the run's.
    pub wrong_keystore: bool,
}

impl Injection {
    /// No state frame is damaged (the key store injections are QEMU's, not the port's).
    pub fn is_empty(&self) -> bool {
        self.flip.is_empty()
            && self.drop.is_empty()
            && self.truncate.is_empty()
            && self.garbage.is_empty()
            && !self.bad_config
            && self.forge.is_empty()
            && self.flip_tag.is_empty()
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
    /// Instructions per step of the commands received: the step and its
    /// MAC work ((step ticks + MAC ticks) × the board's calibration).
    pub instructions: InstructionStats,
    /// Of which the MAC (MAC ticks × the calibration): verifying the state, tagging the previous answer.
    pub mac_instructions: InstructionStats,
    key: Key,
    accepted: bool,
    out: Box<[u8; MAX_WIRE]>,
    /// The refusal `next_msg` just made of an acknowledgement that failed the MAC.
    unauthenticated_refusal: bool,
    /// The configuration last sent (checksum, wake-up, nonce) and when (ns).
    sent_config: Option<(u64, u32, u64, u64)>,
    /// Send times of the last states, by `seq % SENT_RING`: a serial command
    /// does not echo its state's stamp, so the port fills it in.
    sent_ns: [(u64, u64); SENT_RING],
}

/// How many recent state send times the port remembers.
const SENT_RING: usize = 16;

/// The configuration is sent again at most this often while waiting for the
/// acknowledgement (ns): a 904-byte frame takes ≈ 10 ms on a 921,600-baud line.
const CONFIG_RESEND_NS: u64 = 200_000_000;

/// Instructions per step over a run (no allocation: count, sum, min, max).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct InstructionStats {
    /// Steps counted.
    pub count: u64,
    /// Their sum.
    pub sum: u64,
    /// The fewest.
    pub min: u64,
    /// The most.
    pub max: u64,
}

impl InstructionStats {
    fn push(&mut self, n: u64) {
        self.min = if self.count == 0 { n } else { self.min.min(n) };
        self.max = self.max.max(n);
        self.count += 1;
        self.sum += n;
    }
    /// The mean, if any step was counted.
    pub fn mean(&self) -> Option<f64> {
        (self.count > 0).then(|| self.sum as f64 / self.count as f64)
    }
}

impl<S: Read + Write + AsRawFd> SerialPlantPort<S> {
    /// A port on an open stream (the stream may be blocking: reads happen
    /// only after `ppoll` says so), sealing and verifying under the run `key`
    /// (the one the board was provisioned with).
    pub fn new(io: S, wait: Wait, key: Key) -> Self {
        SerialPlantPort {
            io,
            wait,
            rx: Rx::keyed(key.clone(), None),
            tx: Tx::new(Some(key.clone()), 0),
            key,
            accepted: false,
            mac_instructions: InstructionStats::default(),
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
            instructions: InstructionStats::default(),
            out: Box::new([0; MAX_WIRE]),
            unauthenticated_refusal: false,
            sent_config: None,
            sent_ns: [(u64::MAX, 0); SENT_RING],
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
        let (flip, forge, flip_tag) = (self.inject.flip.contains(&k), self.inject.forge.contains(&k), self.inject.flip_tag.contains(&k));
        if flip || forge || flip_tag {
            let mut p = [0u8; MAX_PAYLOAD];
            let other = Key(self.key.0.map(|b| !b));
            let key = if forge { &other } else { &self.key };
            let n = wire::payload(&m, self.tx.next_seq, Some((key, self.tx.session)), &mut p);
            self.tx.next_seq = self.tx.next_seq.wrapping_add(1);
            if flip {
                p[wire::HEADER_BYTES + 20] ^= 0x10; // a byte of η: the CRC catches it
            }
            if flip_tag {
                p[n - wire::CRC_BYTES - 3] ^= 0x10; // a byte of the tag, the CRC made right again
                let c = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&p[..n - wire::CRC_BYTES]);
                p[n - wire::CRC_BYTES..n].copy_from_slice(&c.to_le_bytes());
            }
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
                    Some(Err(Fault::Mac)) => {
                        self.stats.rejected.count(Reject::Mac);
                        if self.rx.last_kind == Some(Kind::Ack) {
                            self.stats.handshake.ack(Some(Reject::Mac));
                        }
                        if let Some(a) = self.rx.refusal.take() {
                            if !self.accepted && self.ack.is_none() {
                                // A board without the run key says why: a refusal, never more.
                                let nonce = self.sent_config.map(|c| c.2).unwrap_or(0);
                                let r = Ack::new(false, nonce, &format!("unauthenticated: {}", a.reason_str()));
                                self.unauthenticated_refusal = true;
                                return Ok(Some(Msg::Ack(Ack { tick_hz: a.tick_hz, calib_insns: a.calib_insns, calib_ticks: a.calib_ticks, ..r })));
                            }
                        }
                    }
                    Some(Err(Fault::Session)) => self.stats.rejected.count(Reject::Session),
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
                if let Some(r) = self.board.insns_per_tick() {
                    self.instructions.push(((c.ticks as u64 + c.mac_ticks as u64) as f64 * r).round() as u64);
                    self.mac_instructions.push((c.mac_ticks as f64 * r).round() as u64);
                }
                let (seq, ns) = self.sent_ns[(f.seq % SENT_RING as u64) as usize];
                f.state_sent_ns = if seq == f.seq { ns } else { 0 };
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

    /// The board's acknowledgement, completed into the seam's
    /// [`ConfigAck`]: the serial one carries acceptance, nonce, reason and
    /// the step clock; the rest is what the board's acceptance of *that*
    /// configuration implies — its checksum (the board checks it, the nonce
    /// ties the answer to it), the wake-up the plant asked for (a board has
    /// one) and f32 (the firmware's precision); the pid is QEMU's, or none.
    ///
    /// An acceptance of the configuration sent (its nonce `p`, sealed in `p`)
    /// moves both directions to the run session `(p, c)` with the board's
    /// nonce `c`; an answer to a resent configuration after that changes
    /// nothing (the board gave it the same `c`).
    fn note_ack(&mut self, a: &Ack) {
        // A refusal that failed the MAC was counted as such when it arrived.
        let verified = !core::mem::take(&mut self.unauthenticated_refusal);
        if self.accepted {
            return;
        }
        let Some((checksum, wait, p, _)) = self.sent_config else {
            self.stats.foreign += 1;
            return;
        };
        // A refusal is only reported (the one a board without the run key
        // sends fails the MAC, so it has no session to check).
        if a.nonce != p || (a.accepted && self.rx.last_session != p) {
            self.stats.handshake.ack(Some(Reject::Session));
            self.stats.foreign += 1;
            return;
        }
        self.board = BoardInfo { tick_hz: a.tick_hz, calib_insns: a.calib_insns, calib_ticks: a.calib_ticks };
        let mut ack = ConfigAck::new(a.accepted, a.nonce, self.local_pid as u64, a.reason_str());
        ack.precision = shared::frame::precision::F32;
        ack.controller_nonce = a.controller_nonce;
        ack.config_checksum = checksum;
        ack.wait = wait;
        if a.accepted {
            let r = crate::fresh::plant_run_session(&self.key, p, &ack);
            self.stats.handshake.ack(r.err());
            match r {
                Ok(s) => {
                    self.accepted = true;
                    self.tx.session = s;
                    self.rx.session = Some(s);
                }
                Err(r) => {
                    self.stats.rejected.count(r);
                    return;
                }
            }
        } else if verified {
            self.stats.handshake.ack(None);
        }
        self.ack = Some(ack);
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
        let now = crate::rt::now_ns();
        if let Some((_, _, nonce, at)) = self.sent_config {
            if nonce == cfg.nonce && now.saturating_sub(at) < CONFIG_RESEND_NS {
                return Ok(());
            }
        }
        let mut c = *cfg;
        if self.inject.bad_config {
            c.checksum ^= 1;
        }
        self.sent_config = Some((c.checksum, c.wait, c.nonce, now));
        self.tx.session = c.nonce;
        self.rx.session = Some(c.nonce);
        self.send(&Msg::Config(c))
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
        self.sent_ns[(st.seq % SENT_RING as u64) as usize] = (st.seq, st.sent_ns);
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
        crate::local_process(self.local_pid)
    }
    fn stats(&self) -> PortStats {
        self.stats
    }
    fn peer_has_pid(&self) -> bool {
        self.local_pid != 0
    }
}
