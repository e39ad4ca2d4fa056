//! Criterion benches of the pieces under the controller step and the IPC
//! path: the model terms the controller evaluates every step (f64 and f32)
//! and the frame encodings and validation the transports use.
//!
//! `cargo bench --bench frames`
//!
//! | group | what |
//! |---|---|
//! | `model/<term>/<f64\|f32>` | `Kin::new` (J(η), its blocks), `jdot_nu` (J̇ν), `c_rb_mul`, `c_a_mul`, `d_mul`, `restoring` on the controller's (scaled) model |
//! | `frame/*` | `StateFrame`/`CommandFrame` `to_bytes`/`from_bytes` (the UDP/UDS encodings), `ConfigFrame` checksum, encode/decode, and the controller's full `Config::from_frame` validation |

use controller::Config;
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use shared::frame::{CommandFrame, ConfigFrame, StateFrame};
use shared::kinematics::Kin;
use shared::vehicle::Model;
use shared::{Real, Vec6};
use sim::scenario::Scenario;
use std::time::Duration;

/// A pose and velocity from the start of Case 1 (non-trivial angles and rates).
const ETA: [f64; 6] = [1.0, 1.0, -1.0, 0.174_532_925_199_432_95, 0.174_532_925_199_432_95, 0.698_131_700_797_731_8];
const NU: [f64; 6] = [0.31, 0.12, 0.18, 0.21, 0.17, 0.19];

fn model_terms<T: Real>(c: &mut Criterion, label: &str) {
    let sc = Scenario::load("case1").unwrap();
    let model = Model::<T>::new(&sc.controller_config().model.cast::<T>()).unwrap();
    let eta: Vec6<T> = Vec6::from(ETA.map(T::of));
    let nu: Vec6<T> = Vec6::from(NU.map(T::of));
    let kin = Kin::new(&eta).unwrap();
    let mut g = c.benchmark_group("model");
    g.bench_function(format!("kin_new/{label}"), |b| b.iter(|| black_box(Kin::new(black_box(&eta)))));
    g.bench_function(format!("jdot_nu/{label}"), |b| b.iter(|| black_box(black_box(&kin).jdot_nu(black_box(&nu)))));
    g.bench_function(format!("c_rb_mul/{label}"), |b| b.iter(|| black_box(model.c_rb_mul(black_box(&nu)))));
    g.bench_function(format!("c_a_mul/{label}"), |b| b.iter(|| black_box(model.c_a_mul(black_box(&nu)))));
    g.bench_function(format!("d_mul/{label}"), |b| b.iter(|| black_box(model.d_mul(black_box(&nu)))));
    g.bench_function(format!("restoring/{label}"), |b| b.iter(|| black_box(model.restoring(black_box(&eta)))));
    g.finish();
}

fn model(c: &mut Criterion) {
    model_terms::<f64>(c, "f64");
    model_terms::<f32>(c, "f32");
}

fn frames(c: &mut Criterion) {
    let mut st = StateFrame::new(12_345, ETA, NU);
    st.sent_ns = 987_654_321;
    let st_bytes = st.to_bytes();
    let cmd = CommandFrame {
        version: shared::frame::FRAME_VERSION,
        seq: 12_345,
        state_sent_ns: 987_654_321,
        compute_ns: 1500,
        u: [12.0, -3.5, 40.0, 7.0, -20.0, 1.0, 0.5, 9.0],
        z2hat: [0.1; 6],
        ..Default::default()
    };
    let cmd_bytes = cmd.to_bytes();
    let sc = Scenario::load("case1").unwrap();
    let cfg_frame: ConfigFrame = sc.controller_config().to_frame(0x0123_4567_89ab_cdef);
    let cfg_bytes = cfg_frame.to_bytes();
    let mut g = c.benchmark_group("frame");
    g.bench_function("state_to_bytes", |b| b.iter(|| black_box(black_box(&st).to_bytes())));
    g.bench_function("state_from_bytes", |b| b.iter(|| black_box(StateFrame::from_bytes(black_box(&st_bytes)))));
    g.bench_function("command_to_bytes", |b| b.iter(|| black_box(black_box(&cmd).to_bytes())));
    g.bench_function("command_from_bytes", |b| b.iter(|| black_box(CommandFrame::from_bytes(black_box(&cmd_bytes)))));
    g.bench_function("config_checksum", |b| b.iter(|| black_box(black_box(&cfg_frame).compute_checksum())));
    g.bench_function("config_to_bytes", |b| b.iter(|| black_box(black_box(&cfg_frame).to_bytes())));
    g.bench_function("config_from_bytes", |b| b.iter(|| black_box(ConfigFrame::from_bytes(black_box(&cfg_bytes)))));
    g.bench_function("config_from_frame_validate", |b| b.iter(|| black_box(Config::<f64>::from_frame(black_box(&cfg_frame)).is_ok())));
    g.finish();
}

fn short() -> Criterion {
    Criterion::default().warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(2))
}

criterion_group! {
    name = benches;
    config = short();
    targets = model, frames
}
criterion_main!(benches);
