//! Thruster dynamics (issue 22, `[thrusters.dynamics]`, `docs/scenario.md`):
//! what a thruster delivers for a command, before the fault model.
//!
//! Each thruster `i` has a state `a_i` (its force, N), at rest at first and
//! advanced once per plant step `h`, before that step's RK4 integration,
//! toward its target; the delivered force is held over the step (the
//! current is held the same way):
//!
//! ```text
//! c   = clamp(u_i, ±limit)                         saturation
//! c   = 0 if |c| < deadband_n                      deadband
//! Δ   = (c − a_i)(1 − e^{−h/T})    (T = 0: Δ = c − a_i)   first-order lag, exact for a held target
//! Δ   = clamp(Δ, ±slew_n_per_s h)                  slew limit
//! a_i = a_i + Δ
//! d_i = a_i if a_i ≥ 0, reverse_gain · a_i if not  reverse efficiency
//! ```
//!
//! and the fault model acts on `d` ([`crate::fault::Actuators::apply`]).
//! With every key at its default (`T = 0`, no slew limit, no deadband,
//! reverse gain 1) `d_i = clamp(u_i)`; a scenario without the section does
//! not build this at all and its plant is bit for bit today's.

use shared::N_THRUSTERS;

/// `[thrusters.dynamics]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThrusterDynamics {
    /// First-order lag time constant `T` (s); 0: none.
    pub time_constant_s: f64,
    /// Largest rate of change of a thruster's force (N/s); `∞`: none.
    pub slew_n_per_s: f64,
    /// Commands smaller than this in magnitude give no thrust (N).
    pub deadband_n: f64,
    /// Reverse thrust efficiency: a negative force is delivered times this.
    pub reverse_gain: f64,
}

impl Default for ThrusterDynamics {
    fn default() -> Self {
        Self { time_constant_s: 0.0, slew_n_per_s: f64::INFINITY, deadband_n: 0.0, reverse_gain: 1.0 }
    }
}

/// The thrusters' state over a run (one per plant).
#[derive(Clone, Debug, PartialEq)]
pub struct Thrusters {
    /// The parameters.
    pub spec: ThrusterDynamics,
    /// `1 − e^{−h/T}` (1 without a lag).
    gain: f64,
    /// `slew_n_per_s · h`.
    max_step: f64,
    /// The forces `a_i` (N).
    pub state: [f64; N_THRUSTERS],
}

impl Thrusters {
    /// At rest, for plant step `h`.
    pub fn new(spec: ThrusterDynamics, h: f64) -> Self {
        let gain = if spec.time_constant_s > 0.0 { 1.0 - libm::exp(-h / spec.time_constant_s) } else { 1.0 };
        Self { spec, gain, max_step: spec.slew_n_per_s * h, state: [0.0; N_THRUSTERS] }
    }

    fn next(&self, u: &[f64; N_THRUSTERS], limit: f64) -> [f64; N_THRUSTERS] {
        let mut a = self.state;
        for i in 0..N_THRUSTERS {
            let mut c = u[i].clamp(-limit, limit);
            if c.abs() < self.spec.deadband_n {
                c = 0.0;
            }
            let d = (c - a[i]) * self.gain;
            a[i] = if d.abs() > self.max_step {
                a[i] + self.max_step.copysign(d)
            } else if self.gain == 1.0 {
                c // no lag: the target itself (a + (c − a) need not be c)
            } else {
                a[i] + d
            };
        }
        a
    }

    fn deliver(&self, a: &[f64; N_THRUSTERS]) -> [f64; N_THRUSTERS] {
        a.map(|x| if x < 0.0 { self.spec.reverse_gain * x } else { x })
    }

    /// Advances the state one plant step toward command `u`; returns the
    /// force delivered over the step (before faults).
    #[inline]
    pub fn advance(&mut self, u: &[f64; N_THRUSTERS], limit: f64) -> [f64; N_THRUSTERS] {
        self.state = self.next(u, limit);
        self.deliver(&self.state)
    }

    /// What [`Thrusters::advance`] would deliver, without advancing.
    pub fn peek(&self, u: &[f64; N_THRUSTERS], limit: f64) -> [f64; N_THRUSTERS] {
        self.deliver(&self.next(u, limit))
    }
}
