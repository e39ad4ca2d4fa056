//! What the link fault injector is asked to do: the faults of each
//! direction, each a [`Trigger`] (a rate, optionally inside a window of
//! sample time). Plain data, `no_std`: the scenario's `[link]` table is
//! parsed into it by `sim::link_keys`, and `link::faults::FaultyPort`
//! applies it above any transport (the semantics are documented there and
//! in `docs/link-faults.md`).

/// When a fault kind hits a frame: a rate, optionally only inside a window.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Trigger {
    /// Probability per frame, in `[0, 1]` (0 = never, 1 = every frame).
    pub rate: f64,
    /// Only frames with `t_k` in `[t0, t1)` (s) can be hit.
    pub window_s: Option<(f64, f64)>,
}

impl Trigger {
    /// Every frame.
    pub fn always() -> Self {
        Self { rate: 1.0, window_s: None }
    }
    /// Each frame with probability `rate`.
    pub fn rate(rate: f64) -> Self {
        Self { rate, window_s: None }
    }
    /// Every frame with `t0 ≤ t_k < t1`.
    pub fn window(t0: f64, t1: f64) -> Self {
        Self { rate: 1.0, window_s: Some((t0, t1)) }
    }
    /// True when the trigger can hit anything.
    pub fn enabled(&self) -> bool {
        self.rate > 0.0 && self.window_s.is_none_or(|(a, b)| b > a)
    }
    /// True when `t` (s) is inside the window (or there is none).
    pub fn in_window(&self, t: f64) -> bool {
        self.window_s.is_none_or(|(a, b)| t >= a && t < b)
    }
}

/// How a corrupted frame is corrupted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Corruption {
    /// `bits` distinct random bit flips in the payload's f64 fields.
    #[default]
    Bitflip,
    /// One random payload field set to NaN.
    Nan,
}

/// The faults of one direction (state frames or command frames).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DirFaults {
    /// Drop the frame.
    pub drop: Trigger,
    /// Delay the frame by [`DirFaults::delay_ms`] + U·[`DirFaults::delay_jitter_ms`].
    pub delay: Trigger,
    /// Fixed part of a delay (ms, ≥ 0).
    pub delay_ms: f64,
    /// Random part of a delay: uniform in `[0, delay_jitter_ms]` (ms, ≥ 0).
    pub delay_jitter_ms: f64,
    /// Deliver the frame twice.
    pub duplicate: Trigger,
    /// Deliver the frame after the next one.
    pub reorder: Trigger,
    /// Corrupt the payload.
    pub corrupt: Trigger,
    /// How ([`Corruption`]).
    pub corrupt_mode: Corruption,
    /// Bit flips per corrupted frame (1..=64, [`Corruption::Bitflip`]).
    pub corrupt_bits: u32,
    /// Replace the payload by the last unfrozen one.
    pub freeze: Trigger,
}

impl Default for DirFaults {
    fn default() -> Self {
        Self {
            drop: Trigger::default(),
            delay: Trigger::default(),
            delay_ms: 0.0,
            delay_jitter_ms: 0.0,
            duplicate: Trigger::default(),
            reorder: Trigger::default(),
            corrupt: Trigger::default(),
            corrupt_mode: Corruption::Bitflip,
            corrupt_bits: 1,
            freeze: Trigger::default(),
        }
    }
}

impl DirFaults {
    /// True when any kind can hit a frame.
    pub fn any(&self) -> bool {
        self.drop.enabled()
            || (self.delay.enabled() && self.delay_ms + self.delay_jitter_ms > 0.0)
            || self.duplicate.enabled()
            || self.reorder.enabled()
            || self.corrupt.enabled()
            || self.freeze.enabled()
    }
}

/// The link faults of a run (`Default` = none: the wrapped port is then a
/// pass-through).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LinkFaults {
    /// Seed of the injector's own random streams (independent of the
    /// scenario's `seed`, so the current and the link faults can be varied
    /// separately).
    pub seed: u64,
    /// Faults on state frames (plant → controller).
    pub state: DirFaults,
    /// Faults on command frames (controller → plant).
    pub command: DirFaults,
}

impl LinkFaults {
    /// True when any fault is configured.
    pub fn any(&self) -> bool {
        self.state.any() || self.command.any()
    }
}
