//! Divergence: the plant state checked at every control sample.
//!
//! A run whose plant state leaves the bounds below stops at that sample: it
//! says when (sample `k`, time `t_k = k h_c`) and why, its metrics cover the
//! samples `0 … k-1` before it, `plant-sim` exits with
//! [`crate::exit::DIVERGED`] (7) and the JSON carries `"diverged": true`.
//!
//! The bounds ([`Bounds::default`], documented in `docs/scenario.md`):
//!
//! | quantity | bound |
//! |---|---|
//! | every component of `η`, `ν` | finite |
//! | distance to the reference `δ = ‖p − p_d‖` | ≤ 1000 m |
//! | body linear velocity `|u|, |v|, |w|` | ≤ 20 m/s |
//! | body angular rate `|p|, |q|, |r|` | ≤ 20 rad/s |
//! | pitch | `|cos θ| ≥ 10⁻³` (Euler kinematics singular at ±90°) |
//!
//! An ODIN-class vehicle at full thrust reaches about 2.1 m/s
//! (`124 v² + 10 v = 4 · 200 N · cos 45°`); anything beyond these bounds is a
//! numerical blow-up or a scenario that no longer describes the vehicle.
//! The initial state is checked against the same bounds when the scenario
//! is read, so sample 0 never diverges.

use shared::Vec6;

/// The bounds a plant state must stay within.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    /// Largest distance to the reference position (m).
    pub max_distance_m: f64,
    /// Largest body linear velocity component (m/s).
    pub max_speed_m_s: f64,
    /// Largest body angular rate component (rad/s).
    pub max_rate_rad_s: f64,
    /// Smallest `|cos θ|`.
    pub min_cos_pitch: f64,
}

impl Default for Bounds {
    fn default() -> Self {
        Self { max_distance_m: 1000.0, max_speed_m_s: 20.0, max_rate_rad_s: 20.0, min_cos_pitch: 1e-3 }
    }
}

/// Why and when a run diverged.
#[derive(Clone, Debug, PartialEq)]
pub struct Divergence {
    /// The sample whose state left the bounds (not logged, not in the metrics).
    pub sample: u64,
    /// Its time `t_k` (s).
    pub t_s: f64,
    /// What left which bound.
    pub reason: String,
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "the plant state diverged at sample {} (t = {:.3} s): {}", self.sample, self.t_s, self.reason)
    }
}

const ETA: [&str; 6] = ["x", "y", "z", "roll", "pitch", "yaw"];
const NU: [&str; 6] = ["u", "v", "w", "p", "q", "r"];

impl Bounds {
    /// The first bound `(η, ν)` violates, if any, against the reference pose `eta_d`.
    pub fn violation(&self, eta: &[f64; 6], nu: &[f64; 6], eta_d: &[f64; 6]) -> Option<String> {
        for i in 0..6 {
            if !eta[i].is_finite() {
                return Some(format!("η {} = {} is not finite", ETA[i], eta[i]));
            }
            if !nu[i].is_finite() {
                return Some(format!("ν {} = {} is not finite", NU[i], nu[i]));
            }
        }
        let d = ((eta[0] - eta_d[0]).powi(2) + (eta[1] - eta_d[1]).powi(2) + (eta[2] - eta_d[2]).powi(2)).sqrt();
        if d > self.max_distance_m {
            return Some(format!("distance to the reference {d:.4e} m exceeds {} m", self.max_distance_m));
        }
        for i in 0..3 {
            if nu[i].abs() > self.max_speed_m_s {
                return Some(format!("body velocity {} = {:.4e} m/s exceeds ±{} m/s", NU[i], nu[i], self.max_speed_m_s));
            }
            if nu[i + 3].abs() > self.max_rate_rad_s {
                return Some(format!("body rate {} = {:.4e} rad/s exceeds ±{} rad/s", NU[i + 3], nu[i + 3], self.max_rate_rad_s));
            }
        }
        if libm::cos(eta[4]).abs() < self.min_cos_pitch {
            return Some(format!("pitch {:.6} rad reached ±90° (|cos θ| < {})", eta[4], self.min_cos_pitch));
        }
        None
    }
}

/// The check `sim::run` makes before sample `k` (default bounds).
#[inline]
pub fn check(k: u64, t: f64, eta: &Vec6<f64>, nu: &Vec6<f64>, eta_d: &Vec6<f64>) -> Option<Divergence> {
    Bounds::default().violation(&(*eta).into(), &(*nu).into(), &(*eta_d).into()).map(|reason| Divergence { sample: k, t_s: t, reason })
}
