//! **Record**: the first `steps` control samples of Case 1 per method, as
//! the firmware replays them (layout: [`shared::replay`], the one definition
//! the firmware reads too).

use controller::{Config, Controller, Method, StepInput};
use shared::frame::{ConfigFrame, StateFrame};
use shared::replay::{self, Header, HEADER_BYTES};
use shared::Real;
use sim::scenario::Scenario;
use sim::{self, Hooks, InProcess, MissPolicy, Sample};

/// The largest recording every target embeds: the smallest `REPLAY` region
/// of the boards of [`super::TARGETS`] (on mps2, 2 MiB less the 4 KiB key
/// store, `KEYSTORE`, after it; `controller/firmware/memory-mps2.x`).
pub const REPLAY_REGION_BYTES: usize = {
    let mut n = usize::MAX;
    let mut i = 0;
    while i < super::TARGETS.len() {
        if super::TARGETS[i].board.replay_region_bytes < n {
            n = super::TARGETS[i].board.replay_region_bytes;
        }
        i += 1;
    }
    n
};

/// What the host recorded for one method.
pub struct MethodRecording {
    /// The method.
    pub method: Method,
    /// Expected f32 out-records (`status`, `u[8]`, `z2hat[6]`, little-endian), one per step.
    pub expected32: Vec<u8>,
    /// The same in f64.
    pub expected64: Vec<u8>,
}

/// The recording the firmware embeds.
pub struct Recording {
    /// Steps per method.
    pub steps: usize,
    /// The bytes ([`shared::replay`] layout).
    pub bytes: Vec<u8>,
    /// Per method, in the order of the bytes.
    pub methods: Vec<MethodRecording>,
}

struct Rec {
    n: usize,
    samples: Vec<Sample>,
}

impl Hooks for Rec {
    fn sample(&mut self, s: &Sample) -> std::io::Result<()> {
        if self.samples.len() < self.n {
            self.samples.push(*s);
        }
        Ok(())
    }
}

fn out_record<T: Real>(out: &controller::Output<T>, buf: &mut Vec<u8>) {
    buf.extend_from_slice(&out.status.to_le_bytes());
    for &x in out.u.iter().chain(out.z2hat.iter()) {
        if core::mem::size_of::<T>() == 4 {
            buf.extend_from_slice(&(x.to_f64() as f32).to_bits().to_le_bytes());
        } else {
            buf.extend_from_slice(&x.to_f64().to_bits().to_le_bytes());
        }
    }
}

fn replay_host<T: Real>(cfg: &Config<f64>, states: &[StateFrame]) -> Result<(Vec<u8>, Vec<controller::Output<T>>), String> {
    let mut ctrl = Controller::<T>::new(cfg.cast::<T>()).map_err(|e| format!("host controller refused the config: {e}"))?;
    let mut bytes = Vec::with_capacity(states.len() * replay::out_bytes(core::mem::size_of::<T>()));
    let mut outs = Vec::with_capacity(states.len());
    for st in states {
        let out = ctrl.step(&StepInput { k: st.seq, eta: st.eta.map(T::of), nu: st.nu.map(T::of) });
        out_record(&out, &mut bytes);
        outs.push(out);
    }
    Ok((bytes, outs))
}

/// Runs Case 1 per method on the host and builds the recording.
pub fn record(steps: usize) -> Result<Recording, String> {
    let base = Scenario::load("case1").map_err(|e| e.to_string())?;
    let total = base.samples() as usize;
    if steps == 0 || steps > total {
        return Err(format!("--steps must be in 1..={total} (Case 1 has {total} control samples)"));
    }
    let n_methods = Method::ALL.len();
    if replay::recording_bytes(n_methods, steps) > REPLAY_REGION_BYTES {
        return Err(format!(
            "--steps {steps}: the recording would take {} B, more than the firmware's {REPLAY_REGION_BYTES} B REPLAY region (memory-<board>.x); at most {} steps",
            replay::recording_bytes(n_methods, steps),
            (REPLAY_REGION_BYTES - replay::recording_bytes(n_methods, 0)) / (n_methods * replay::STEP_BYTES)
        ));
    }
    let mut bytes = Vec::with_capacity(replay::recording_bytes(n_methods, steps));
    bytes.extend_from_slice(&Header { methods: n_methods, steps }.to_bytes());
    let mut methods = Vec::new();
    for m in Method::ALL {
        let mut sc = base.clone().with_method(m);
        sc.duration_s = steps as f64 * sc.control_period_s;
        // The states the f64 closed loop visits.
        let mut link = InProcess::<f64>::new(&sc).map_err(|e| e.to_string())?;
        let mut rec = Rec { n: steps, samples: Vec::with_capacity(steps) };
        sim::run(&sc, &mut link, &mut rec, MissPolicy::default(), &sim::no_clock).map_err(|e| e.to_string())?;
        if rec.samples.len() != steps {
            return Err(format!("{}: recorded {} samples, wanted {steps}", m.id(), rec.samples.len()));
        }
        // The configuration travels as bytes; the host decodes it the same way the MCU does.
        let cfg = sc.controller_config();
        let cbytes = cfg.to_frame(0x0D1_0000 + m.code() as u64).to_bytes();
        let cfg_rt = Config::<f64>::from_frame(&ConfigFrame::from_bytes(&cbytes)).map_err(|e| format!("config frame refused on the host: {e}"))?;
        if cfg_rt != cfg {
            return Err(format!("{}: the configuration changed in a frame round trip", m.id()));
        }
        let states: Vec<StateFrame> = rec.samples.iter().map(|s| StateFrame::from_bytes(&StateFrame::new(s.k, s.meas_eta, s.meas_nu).to_bytes())).collect();
        let (expected64, outs64) = replay_host::<f64>(&cfg_rt, &states)?;
        for (s, o) in rec.samples.iter().zip(&outs64) {
            if s.missed || s.u != o.u || s.status != o.status || s.z2hat != o.z2hat {
                return Err(format!("{}: the f64 replay differs from the closed loop at k = {}", m.id(), s.k));
            }
        }
        let (expected32, _) = replay_host::<f32>(&cfg_rt, &states)?;
        bytes.extend_from_slice(&cbytes);
        for st in &states {
            bytes.extend_from_slice(&st.to_bytes());
        }
        bytes.extend_from_slice(&expected32);
        bytes.extend_from_slice(&expected64);
        methods.push(MethodRecording { method: m, expected32, expected64 });
    }
    // The one layout definition reads back what was written.
    Header::parse(&bytes).map_err(|e| format!("the recorder wrote a recording its own layout refuses: {e}"))?;
    debug_assert_eq!(bytes.len(), HEADER_BYTES + n_methods * replay::method_bytes(steps));
    Ok(Recording { steps, bytes, methods })
}
