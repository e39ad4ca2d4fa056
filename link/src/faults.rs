//! # A link that misbehaves on purpose: the fault injector
//!
//! The kernel of a HIL bench seldom has `netem`, and a microcontroller's UART
//! has no such thing at all, so the faults a real link shows are made here,
//! above any transport: [`FaultyPort`] wraps any [`PlantPort`] (iceoryx2,
//! UDP, UDS, Zenoh, serial, the in-memory [`crate::loopback`]) and applies
//! [`LinkFaults`] to the **state frames on their way out** and to the
//! **command frames on their way in**. The controller, the plant's miss
//! policy and the statistics above the port see exactly what a lossy, slow,
//! noisy link would give them — which is what makes their reaction testable
//! (like PX4's failure injection).
//!
//! ## The faults (per direction: state frames, command frames)
//!
//! A frame of sample `k` has the time `t_k = k·h_c` (the configuration's
//! control period, taken from the [`ConfigFrame`] the plant sends; wall
//! time plays no part in the decisions, so a run is reproducible). Each kind
//! has a [`Trigger`]: the frame is hit when `t_k` lies in the trigger's
//! window `[t0, t1)` (if it has one) and a uniform draw `U ∈ (0, 1)` from the
//! kind's own random stream is below its rate `r`:
//!
//! ```text
//!   hit_k = (window = none ∨ t0 ≤ t_k < t1) ∧ U_k < r
//! ```
//!
//! | kind | what it does to a hit frame |
//! |---|---|
//! | drop | the frame never reaches the other side |
//! | delay | held back `d = d_fixed + U'·d_jitter` (U' uniform) on the monotonic clock, then delivered |
//! | duplicate | delivered twice |
//! | reorder | held back until the next frame of the same direction has been delivered, then delivered after it |
//! | corrupt | `bits` distinct random bit flips, or one field set to NaN, in the payload (`η`, `ν` of a state; `u`, `ẑ2` of a command); headers (`version`, `seq`, flags, timestamps) are left alone — a real link's CRC or MAC drops such frames, which `drop` models |
//! | freeze | the payload is replaced by that of the last frame that was not frozen (a stale state — or command — repeated under a fresh `seq`) |
//!
//! **Determinism.** Each (direction, kind) has its own xoshiro256++ stream
//! ([`shared::rng::Rng`]) seeded from [`LinkFaults::seed`] and the kind, and
//! one draw is taken per frame for every enabled kind whether or not another
//! kind hits the same frame: enabling one kind never shifts another's draws,
//! and the same seed gives the same hits, frame for frame, on every
//! transport. **Precedence** when several kinds hit one frame: drop wins;
//! freeze, corrupt and duplicate combine; a delayed frame is not also
//! reordered. Only what was applied is counted ([`FaultCounts`]).
//!
//! **Real-time path.** Both queues (delayed frames, the held reordered
//! frame) are fixed-capacity arrays allocated when the port is built: the
//! wrapped port's send/receive allocate nothing more than the inner port
//! does. A delayed frame that finds its queue full is dropped and counted in
//! [`FaultCounts::queue_overflows`] (never silently).
//!
//! **Lock-step.** A lock-step plant waits for each command without a
//! deadline, so a frame lost here (dropped, lost to a full queue, or held
//! back for a successor that lock-step never sends) would stall it: the
//! port reports the loss ([`PlantPort::lost`]; `recv_command_until` returns
//! `Ok(None)` at once, once per sample) and the plant counts the sample a
//! miss — the deterministic counterpart of a passed deadline. Delayed frames
//! are not lost: lock-step waits for them.
//!
//! The keys of the scenario's `[link]` table and of the command line are
//! parsed by `sim::link_keys` (documented in `docs/link-faults.md`); what
//! they give is plain data, [`LinkFaults`] (`shared::link_faults`).

use crate::rt::now_ns;
use crate::{Liveness, PlantPort, PortStats, RecvError, SendError, Wait};
use serde::Serialize;
use shared::frame::{CommandFrame, ConfigAck, ConfigFrame, StateFrame};
pub use shared::link_faults::{Corruption, DirFaults, LinkFaults, Trigger};
use shared::rng::Rng;

/// What the injector did, per kind (the JSON's `link_faults` object).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct FaultCounts {
    /// State frames dropped.
    pub dropped_states: u64,
    /// Command frames dropped.
    pub dropped_commands: u64,
    /// State frames delayed.
    pub delayed_states: u64,
    /// Command frames delayed.
    pub delayed_commands: u64,
    /// State frames delivered twice.
    pub duplicated_states: u64,
    /// Command frames delivered twice.
    pub duplicated_commands: u64,
    /// State frames delivered after their successor.
    pub reordered_states: u64,
    /// Command frames delivered after their successor.
    pub reordered_commands: u64,
    /// State frames corrupted.
    pub corrupted_states: u64,
    /// Command frames corrupted.
    pub corrupted_commands: u64,
    /// State frames whose payload was a stale one.
    pub frozen_states: u64,
    /// Command frames whose payload was a stale one.
    pub frozen_commands: u64,
    /// Delayed frames dropped because the delay queue was full.
    pub queue_overflows: u64,
}

impl FaultCounts {
    /// Total number of faults applied.
    pub fn total(&self) -> u64 {
        self.dropped_states
            + self.dropped_commands
            + self.delayed_states
            + self.delayed_commands
            + self.duplicated_states
            + self.duplicated_commands
            + self.reordered_states
            + self.reordered_commands
            + self.corrupted_states
            + self.corrupted_commands
            + self.frozen_states
            + self.frozen_commands
            + self.queue_overflows
    }
}

/// Frames that can be delayed: a payload of f64 fields the injector may
/// corrupt or freeze.
trait Payload: Copy + Default {
    const FIELDS: usize;
    fn field(&mut self, i: usize) -> &mut f64;
    fn seq(&self) -> u64;
    fn copy_payload(&mut self, from: &Self);
}

impl Payload for StateFrame {
    const FIELDS: usize = 12;
    fn field(&mut self, i: usize) -> &mut f64 {
        if i < 6 {
            &mut self.eta[i]
        } else {
            &mut self.nu[i - 6]
        }
    }
    fn seq(&self) -> u64 {
        self.seq
    }
    fn copy_payload(&mut self, from: &Self) {
        self.eta = from.eta;
        self.nu = from.nu;
    }
}

impl Payload for CommandFrame {
    const FIELDS: usize = 14;
    fn field(&mut self, i: usize) -> &mut f64 {
        if i < 8 {
            &mut self.u[i]
        } else {
            &mut self.z2hat[i - 8]
        }
    }
    fn seq(&self) -> u64 {
        self.seq
    }
    fn copy_payload(&mut self, from: &Self) {
        self.u = from.u;
        self.z2hat = from.z2hat;
        self.status = from.status;
    }
}

/// Capacity of each delay queue (frames in flight).
pub const QUEUE_CAPACITY: usize = 512;

/// A fixed-capacity queue of frames with due times, delivered earliest due
/// first (insertion order among equal due times). Allocated once.
struct DueQueue<F> {
    slots: Vec<Option<(u64, u64, F)>>,
    order: u64,
    len: usize,
}

impl<F: Copy> DueQueue<F> {
    fn new() -> Self {
        Self { slots: vec![None; QUEUE_CAPACITY], order: 0, len: 0 }
    }
    /// False when full.
    fn push(&mut self, due_ns: u64, f: F) -> bool {
        match self.slots.iter_mut().find(|s| s.is_none()) {
            Some(s) => {
                *s = Some((due_ns, self.order, f));
                self.order += 1;
                self.len += 1;
                true
            }
            None => false,
        }
    }
    fn earliest(&self) -> Option<usize> {
        if self.len == 0 {
            return None;
        }
        let mut best: Option<(usize, u64, u64)> = None;
        for (i, s) in self.slots.iter().enumerate() {
            if let Some((d, o, _)) = s {
                if best.is_none_or(|(_, bd, bo)| (*d, *o) < (bd, bo)) {
                    best = Some((i, *d, *o));
                }
            }
        }
        best.map(|b| b.0)
    }
    fn next_due(&self) -> Option<u64> {
        self.earliest().and_then(|i| self.slots[i].map(|s| s.0))
    }
    fn pop_due(&mut self, now: u64) -> Option<F> {
        let i = self.earliest()?;
        match self.slots[i] {
            Some((d, _, f)) if d <= now => {
                self.slots[i] = None;
                self.len -= 1;
                Some(f)
            }
            _ => None,
        }
    }
    fn len(&self) -> usize {
        self.len
    }
}

/// The decisions for one frame (one draw per enabled kind, always).
#[derive(Clone, Copy, Debug, Default)]
struct Hits {
    drop: bool,
    delay_ns: Option<u64>,
    duplicate: bool,
    reorder: bool,
    corrupt: bool,
    freeze: bool,
}

/// The random streams and the decision rule of one direction.
struct Dir {
    f: DirFaults,
    /// drop, delay, delay amount, duplicate, reorder, corrupt, corrupt where, freeze.
    rng: [Rng; 8],
}

impl Dir {
    fn new(f: DirFaults, seed: u64, dir: u64) -> Self {
        // One stream per (direction, kind): seeds far apart in SplitMix64's sequence.
        let rng = core::array::from_fn(|i| Rng::new(seed ^ (dir << 60) ^ ((i as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15))));
        Self { f, rng }
    }
    fn hit(t: &Trigger, rng: &mut Rng, time: f64) -> bool {
        if !t.enabled() {
            return false;
        }
        // Draw first, so the stream advances once per frame whatever the window says.
        let u = rng.uniform_open();
        t.in_window(time) && u < t.rate
    }
    fn decide(&mut self, time: f64) -> Hits {
        let f = self.f;
        let [r_drop, r_delay, r_amount, r_dup, r_reorder, r_corrupt, _, r_freeze] = &mut self.rng;
        let delay_on = f.delay_ms + f.delay_jitter_ms > 0.0;
        let delayed = delay_on && Self::hit(&f.delay, r_delay, time);
        let delay_ns = if delayed {
            let extra = if f.delay_jitter_ms > 0.0 { r_amount.uniform_open() * f.delay_jitter_ms } else { 0.0 };
            Some(((f.delay_ms + extra) * 1e6).round() as u64)
        } else {
            None
        };
        Hits {
            drop: Self::hit(&f.drop, r_drop, time),
            delay_ns,
            duplicate: Self::hit(&f.duplicate, r_dup, time),
            reorder: Self::hit(&f.reorder, r_reorder, time),
            corrupt: Self::hit(&f.corrupt, r_corrupt, time),
            freeze: Self::hit(&f.freeze, r_freeze, time),
        }
    }
    /// Corrupts the payload of `fr` as configured.
    fn corrupt<F: Payload>(&mut self, fr: &mut F) {
        let r = &mut self.rng[6];
        match self.f.corrupt_mode {
            Corruption::Nan => {
                let i = (r.next_u64() % F::FIELDS as u64) as usize;
                *fr.field(i) = f64::NAN;
            }
            Corruption::Bitflip => {
                // Distinct (field, bit) positions: a second flip never undoes the first.
                let total = F::FIELDS as u64 * 64;
                let n = self.f.corrupt_bits.clamp(1, 64) as usize;
                let mut chosen = [u64::MAX; 64];
                let mut m = 0;
                while m < n {
                    let p = r.next_u64() % total;
                    if !chosen[..m].contains(&p) {
                        chosen[m] = p;
                        m += 1;
                    }
                }
                for &p in &chosen[..n] {
                    let x = fr.field((p / 64) as usize);
                    *x = f64::from_bits(x.to_bits() ^ (1u64 << (p % 64)));
                }
            }
        }
    }
}

/// One direction's frames in flight and the last unfrozen payload.
struct Flight<F> {
    queue: DueQueue<F>,
    held: Option<F>,
    last: Option<F>,
}

impl<F: Payload> Flight<F> {
    fn new() -> Self {
        Self { queue: DueQueue::new(), held: None, last: None }
    }
}

/// What [`apply`] did with a frame.
struct Applied<F> {
    /// Copies to deliver now (0, 1 or 2; the rest is queued or held).
    now: u32,
    /// The frame as it is to be delivered.
    frame: F,
    /// Nothing of it is on its way: dropped (or lost to a full queue), or
    /// held back until a successor that lock-step never sends.
    lost: bool,
}

/// Applies the decided faults to one frame.
fn apply<F: Payload>(dir: &mut Dir, fl: &mut Flight<F>, fr: &F, period_s: f64, counts: [&mut u64; 6], overflows: &mut u64, now: u64) -> Applied<F> {
    let [dropped, delayed, duplicated, reordered, corrupted, frozen] = counts;
    let h = dir.decide(fr.seq() as f64 * period_s);
    if h.drop {
        *dropped += 1;
        return Applied { now: 0, frame: *fr, lost: true };
    }
    let mut f = *fr;
    match (h.freeze, fl.last) {
        (true, Some(last)) => {
            f.copy_payload(&last);
            *frozen += 1;
        }
        _ => fl.last = Some(*fr),
    }
    if h.corrupt {
        dir.corrupt(&mut f);
        *corrupted += 1;
    }
    let copies = if h.duplicate {
        *duplicated += 1;
        2
    } else {
        1
    };
    if let Some(d) = h.delay_ns {
        let mut queued = 0;
        for _ in 0..copies {
            queued += fl.queue.push(now.saturating_add(d), f) as u32;
        }
        if queued == copies {
            *delayed += 1;
        } else {
            *overflows += 1;
        }
        return Applied { now: 0, frame: f, lost: queued == 0 };
    }
    if h.reorder && fl.held.is_none() {
        fl.held = Some(f);
        *reordered += 1;
        // With a duplicate, one copy goes now and the original after the next frame.
        return Applied { now: copies - 1, frame: f, lost: copies == 1 };
    }
    Applied { now: copies, frame: f, lost: false }
}

/// A [`PlantPort`] whose traffic suffers [`LinkFaults`] (see the module doc).
pub struct FaultyPort<P> {
    inner: P,
    faults: LinkFaults,
    state_dir: Dir,
    command_dir: Dir,
    states: Flight<StateFrame>,
    commands: Flight<CommandFrame>,
    /// Commands ready to hand out now (duplicates, a released reordered one).
    ready: DueQueue<CommandFrame>,
    period_s: f64,
    counts: FaultCounts,
    /// The sample of the last state sent (the one whose command the plant awaits).
    awaiting: Option<u64>,
    /// The last sample whose state, and whose command, was lost here.
    lost_state: Option<u64>,
    lost_command: Option<u64>,
    /// The sample for which a loss has been reported by an early `Ok(None)`.
    told: Option<u64>,
}

impl<P: PlantPort> FaultyPort<P> {
    /// Wraps `inner`.
    pub fn new(inner: P, faults: LinkFaults) -> Self {
        Self {
            inner,
            state_dir: Dir::new(faults.state, faults.seed, 1),
            command_dir: Dir::new(faults.command, faults.seed, 2),
            states: Flight::new(),
            commands: Flight::new(),
            ready: DueQueue::new(),
            period_s: 0.0,
            counts: FaultCounts::default(),
            awaiting: None,
            lost_state: None,
            lost_command: None,
            told: None,
            faults,
        }
    }
    /// What was injected so far.
    pub fn counts(&self) -> FaultCounts {
        self.counts
    }
    /// The configuration.
    pub fn faults(&self) -> &LinkFaults {
        &self.faults
    }
    /// Frames still in flight inside the injector (delayed, held back, ready):
    /// states, commands.
    pub fn in_flight(&self) -> (usize, usize) {
        (self.states.queue.len() + self.states.held.is_some() as usize, self.commands.queue.len() + self.commands.held.is_some() as usize + self.ready.len())
    }
    /// The wrapped port, mutably.
    pub fn inner_mut(&mut self) -> &mut P {
        &mut self.inner
    }
    /// The wrapped port.
    pub fn inner(&self) -> &P {
        &self.inner
    }
    /// Unwraps.
    pub fn into_inner(self) -> P {
        self.inner
    }

    /// Sends a state on the wire; a held (reordered) state follows it.
    fn wire_state(&mut self, st: &StateFrame) -> Result<(), SendError> {
        self.inner.send_state(st)?;
        if let Some(h) = self.states.held.take() {
            self.inner.send_state(&h)?;
        }
        Ok(())
    }

    /// Sends every delayed state that is due.
    fn release_states(&mut self, now: u64) -> Result<(), SendError> {
        while let Some(st) = self.states.queue.pop_due(now) {
            self.wire_state(&st)?;
        }
        Ok(())
    }

    /// A command is handed to the layer above; a held one becomes ready.
    fn deliver(&mut self, c: CommandFrame) -> CommandFrame {
        if let Some(h) = self.commands.held.take() {
            if !self.ready.push(0, h) {
                self.counts.queue_overflows += 1;
            }
        }
        c
    }
}

impl<P: PlantPort> PlantPort for FaultyPort<P> {
    fn transport(&self) -> &'static str {
        self.inner.transport()
    }
    fn wait(&self) -> Wait {
        self.inner.wait()
    }
    fn connect_args(&self) -> Vec<String> {
        self.inner.connect_args()
    }
    fn run_key(&self) -> Option<&crate::root::key::RunKey> {
        self.inner.run_key()
    }
    fn send_config(&mut self, cfg: &ConfigFrame) -> Result<(), SendError> {
        if cfg.control_period_s.is_finite() && cfg.control_period_s > 0.0 {
            self.period_s = cfg.control_period_s;
        }
        self.inner.send_config(cfg)
    }
    fn poll_ack(&mut self) -> Result<Option<ConfigAck>, RecvError> {
        self.inner.poll_ack()
    }
    fn send_state(&mut self, st: &StateFrame) -> Result<(), SendError> {
        let now = now_ns();
        self.release_states(now)?;
        let c = &mut self.counts;
        let counts =
            [&mut c.dropped_states, &mut c.delayed_states, &mut c.duplicated_states, &mut c.reordered_states, &mut c.corrupted_states, &mut c.frozen_states];
        let a = apply(&mut self.state_dir, &mut self.states, st, self.period_s, counts, &mut c.queue_overflows, now);
        self.awaiting = Some(st.seq);
        if a.lost {
            self.lost_state = Some(st.seq);
        }
        match a.now {
            0 => Ok(()),
            1 => self.wire_state(&a.frame),
            _ => {
                self.wire_state(&a.frame)?;
                self.inner.send_state(&a.frame)
            }
        }
    }
    fn recv_command_until(&mut self, deadline_ns: u64) -> Result<Option<CommandFrame>, RecvError> {
        let mut polled = false;
        loop {
            let now = now_ns();
            if let Some(c) = self.ready.pop_due(u64::MAX) {
                return Ok(Some(self.deliver(c)));
            }
            if let Some(c) = self.commands.queue.pop_due(now) {
                return Ok(Some(self.deliver(c)));
            }
            // Delayed states fall due while the plant waits for a command.
            self.release_states(now).map_err(|e| RecvError::Transport(format!("releasing a delayed state: {e}")))?;
            // The awaited sample's frame was lost here: say so at once, once
            // (a lock-step plant then asks `lost` and counts a miss).
            if let Some(k) = self.awaiting.filter(|k| self.lost(*k) && self.told != Some(*k)) {
                self.told = Some(k);
                return Ok(None);
            }
            if polled && now >= deadline_ns {
                return Ok(None);
            }
            let mut wake = deadline_ns;
            for d in [self.commands.queue.next_due(), self.states.queue.next_due()].into_iter().flatten() {
                wake = wake.min(d.max(now));
            }
            polled = true;
            let Some(c) = self.inner.recv_command_until(wake)? else { continue };
            let cs = &mut self.counts;
            let counts = [
                &mut cs.dropped_commands,
                &mut cs.delayed_commands,
                &mut cs.duplicated_commands,
                &mut cs.reordered_commands,
                &mut cs.corrupted_commands,
                &mut cs.frozen_commands,
            ];
            let a = apply(&mut self.command_dir, &mut self.commands, &c, self.period_s, counts, &mut cs.queue_overflows, now_ns());
            if a.lost {
                self.lost_command = Some(c.seq);
            }
            match a.now {
                0 => continue,
                1 => return Ok(Some(self.deliver(a.frame))),
                _ => {
                    if !self.ready.push(0, a.frame) {
                        self.counts.queue_overflows += 1;
                    }
                    return Ok(Some(self.deliver(a.frame)));
                }
            }
        }
    }
    fn peer(&mut self, pid: u32) -> Liveness {
        self.inner.peer(pid)
    }
    fn stats(&self) -> PortStats {
        self.inner.stats()
    }
    fn peer_has_pid(&self) -> bool {
        self.inner.peer_has_pid()
    }
    fn lost(&self, seq: u64) -> bool {
        self.lost_state == Some(seq) || self.lost_command == Some(seq) || self.inner.lost(seq)
    }
}
