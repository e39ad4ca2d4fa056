//! The controller's side of the frame protocol: one state frame in, one
//! command frame out. Used unchanged by the in-process loop, the controller
//! process and the firmware, so every transport computes the same bits.

use crate::step::{Controller, StepInput};
use shared::frame::{status, CommandFrame, StateFrame, FRAME_VERSION};
use shared::Real;

/// Runs one controller step on a state frame and packs the command frame.
///
/// A frame of another layout version is answered with zero thrust and
/// [`status::BAD_VERSION`]; `compute_ns` is left 0 for the caller to fill.
pub fn respond<T: Real>(ctrl: &mut Controller<T>, st: &StateFrame) -> CommandFrame {
    let mut cmd = CommandFrame { version: FRAME_VERSION, seq: st.seq, state_sent_ns: st.sent_ns, ..Default::default() };
    if st.version != FRAME_VERSION {
        cmd.status = status::BAD_VERSION;
        return cmd;
    }
    let inp = StepInput { k: st.seq, eta: st.eta.map(T::of), nu: st.nu.map(T::of) };
    let out = ctrl.step(&inp);
    cmd.status = out.status;
    cmd.u = out.u.map(|x| x.to_f64());
    cmd.z2hat = out.z2hat.map(|x| x.to_f64());
    cmd
}
