//! Sensors (issue 22, `[sensors.<channel>]`, `docs/scenario.md`): what the
//! controller receives instead of the plant's exact `η`, `ν`.
//!
//! A channel measures some of the twelve states: `position` (x, y, z),
//! `depth` (z; overrides position's z when both are present), `attitude`
//! (φ, θ, ψ), `velocity` (u, v, w), `angular_rate` (p, q, r). A channel
//! that is absent passes the truth through; with no `[sensors]` table at
//! all nothing here runs.
//!
//! A channel samples the truth every `m` plant steps (`m = 1/(rate_hz h_p)`,
//! by default one control period), at plant steps `0, m, 2m, …`; sample `j`
//! is delivered `L = latency_s / h_p` plant steps after it was taken. At
//! control sample `k` (plant step `n = k r`) the controller receives the
//! newest delivered sample, `j = ⌊(n − L)/m⌋` (sample 0 — the initial
//! state — while nothing has arrived yet), and holds it until the next:
//!
//! ```text
//! b_j = b_{j−1} + bias_walk_std √(m h_p) N(0,1)     (b_0 = bias; per axis)
//! y_j = x(j m h_p) + b_j + noise_std N(0,1)          (per axis)
//! y_j = y_{j−1} with probability dropout_rate        (j ≥ 1; the whole channel)
//! ```
//!
//! Every channel draws its noise, its walk and its dropouts from three
//! streams of its own, derived from the scenario's seed ([`stream`]): the
//! current keeps `Rng::new(seed)`, and enabling one part moves no draw of
//! another. A term whose parameter is zero is not added (so a channel with
//! every key zero delivers the truth bit for bit, `-0.0` included).

use shared::rng::Rng;

/// The channels: name, number of axes, index of the first in `[η; ν]`.
pub const CHANNELS: [(&str, usize, usize); 5] = [("position", 3, 0), ("depth", 1, 2), ("attitude", 3, 3), ("velocity", 3, 6), ("angular_rate", 3, 9)];

/// Largest `latency_s` (s).
pub const MAX_LATENCY_S: f64 = 1.0;

/// One `[sensors.<channel>]` table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorSpec {
    /// White noise standard deviation (the channel's unit).
    pub noise_std: f64,
    /// Constant bias per axis (the channel's unit; depth uses `bias[0]`).
    pub bias: [f64; 3],
    /// Bias random walk rate (unit/√s).
    pub bias_walk_std: f64,
    /// Plant steps per sensor sample (`None`: one control period).
    pub steps_per_sample: Option<u64>,
    /// Delivery delay in plant steps.
    pub latency_steps: u64,
    /// Probability that a sample is lost (the last one is held).
    pub dropout_rate: f64,
}

impl Default for SensorSpec {
    fn default() -> Self {
        Self { noise_std: 0.0, bias: [0.0; 3], bias_walk_std: 0.0, steps_per_sample: None, latency_steps: 0, dropout_rate: 0.0 }
    }
}

/// `[sensors]`: one entry per [`CHANNELS`] entry, `None` when absent.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct SensorsSpec(pub [Option<SensorSpec>; 5]);

impl SensorsSpec {
    /// Whether any channel is present.
    pub fn any(&self) -> bool {
        self.0.iter().any(Option::is_some)
    }
}

/// The seed of stream `id` of the scenario seed `seed` (SplitMix64's
/// finaliser over both, so nearby seeds and ids give unrelated streams).
pub fn stream(seed: u64, id: u64) -> u64 {
    fn mix(mut z: u64) -> u64 {
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    mix(seed ^ mix(0x5e45_0000_0000_0000 ^ id.wrapping_add(1).wrapping_mul(0x9e37_79b9_7f4a_7c15)))
}

#[derive(Clone, Debug)]
struct Chan {
    axes: usize,
    first: usize,
    spec: SensorSpec,
    m: u64,
    walk_sd: f64,
    bias: [f64; 3],
    last: Option<u64>,
    value: [f64; 3],
    noise: Rng,
    walk: Rng,
    drop: Rng,
}

/// The sensors of one run.
#[derive(Clone, Debug)]
pub struct Sensors {
    chans: Vec<Chan>,
    /// The truth `[η; ν]` of the last `hist.len()` plant steps, step `n` at `n % len`.
    hist: Vec<[f64; 12]>,
}

impl Sensors {
    /// The sensors of a scenario (`r` plant steps of `h` per control period).
    pub fn new(spec: &SensorsSpec, seed: u64, h: f64, r: u64) -> Self {
        let mut chans = Vec::new();
        let mut cap = 1;
        for (c, s) in spec.0.iter().enumerate() {
            let Some(s) = s else { continue };
            let (_, axes, first) = CHANNELS[c];
            let m = s.steps_per_sample.unwrap_or(r).max(1);
            cap = cap.max((s.latency_steps + m) as usize + 1);
            let id = 3 * c as u64;
            chans.push(Chan {
                axes,
                first,
                spec: *s,
                m,
                walk_sd: s.bias_walk_std * libm::sqrt(m as f64 * h),
                bias: s.bias,
                last: None,
                value: [0.0; 3],
                noise: Rng::new(stream(seed, id)),
                walk: Rng::new(stream(seed, id + 1)),
                drop: Rng::new(stream(seed, id + 2)),
            });
        }
        Self { chans, hist: vec![[0.0; 12]; cap] }
    }

    /// Records the truth at plant step `n` (every step, from `n = 0`).
    #[inline]
    pub fn record(&mut self, n: u64, eta: &[f64; 6], nu: &[f64; 6]) {
        let len = self.hist.len() as u64;
        let x = &mut self.hist[(n % len) as usize];
        x[..6].copy_from_slice(eta);
        x[6..].copy_from_slice(nu);
    }

    /// What the controller receives at plant step `n` (recorded already).
    pub fn measure(&mut self, n: u64) -> ([f64; 6], [f64; 6]) {
        let len = self.hist.len() as u64;
        let mut y = self.hist[(n % len) as usize];
        for ch in &mut self.chans {
            let l = ch.spec.latency_steps;
            let j = if n >= l { (n - l) / ch.m } else { 0 };
            if ch.last != Some(j) {
                let x = self.hist[((j * ch.m) % len) as usize];
                ch.sample(j, &x);
            }
            y[ch.first..ch.first + ch.axes].copy_from_slice(&ch.value[..ch.axes]);
        }
        let mut eta = [0.0; 6];
        let mut nu = [0.0; 6];
        eta.copy_from_slice(&y[..6]);
        nu.copy_from_slice(&y[6..]);
        (eta, nu)
    }
}

impl Chan {
    /// Takes sample `j` (the next one) of truth `x`.
    fn sample(&mut self, j: u64, x: &[f64; 12]) {
        let s = self.spec;
        if j > 0 && s.bias_walk_std > 0.0 {
            for a in 0..self.axes {
                self.bias[a] += self.walk_sd * self.walk.normal();
            }
        }
        let biased = s.bias_walk_std > 0.0 || self.bias[..self.axes].iter().any(|b| *b != 0.0);
        let mut v = [0.0; 3];
        for a in 0..self.axes {
            v[a] = x[self.first + a];
            if biased {
                v[a] += self.bias[a];
            }
            if s.noise_std > 0.0 {
                v[a] += s.noise_std * self.noise.normal();
            }
        }
        let dropped = j > 0 && s.dropout_rate > 0.0 && self.drop.uniform_open() < s.dropout_rate;
        if !dropped {
            self.value = v;
        }
        self.last = Some(j);
    }
}
