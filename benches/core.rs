//! Criterion benches of the code paths the control loop runs: one
//! controller step per method (f64, f32), one plant RK4 step, and a whole
//! 120 s Case 1 run in-process (120 000 plant steps, 12 000 control steps).
//!
//! `cargo bench --bench core`

use controller::{Controller, Method, StepInput};
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use shared::Real;
use sim::scenario::Scenario;
use sim::{self, InProcess, MissPolicy, NoHooks};
use std::time::Duration;

/// States visited by the closed loop during the first seconds of Case 1, so
/// the step is timed on realistic inputs (errors, velocities, ramp phase).
fn states(sc: &Scenario, n: usize) -> Vec<(u64, [f64; 6], [f64; 6])> {
    struct Rec(Vec<(u64, [f64; 6], [f64; 6])>, usize);
    impl sim::Hooks for Rec {
        fn sample(&mut self, s: &sim::Sample) -> std::io::Result<()> {
            if self.0.len() < self.1 {
                self.0.push((s.k, s.eta, s.nu));
            }
            Ok(())
        }
    }
    let mut link = InProcess::<f64>::new(sc).unwrap();
    let mut rec = Rec(Vec::with_capacity(n), n);
    sim::run(sc, &mut link, &mut rec, MissPolicy::default(), &sim::no_clock).unwrap();
    rec.0
}

fn bench_step<T: Real>(c: &mut Criterion, label: &str) {
    let base = Scenario::load("case1").unwrap();
    let st = states(&base, 2000);
    for m in Method::ALL {
        let sc = base.clone().with_method(m);
        let mut ctrl = Controller::<T>::new(sc.controller_config().cast::<T>()).unwrap();
        let inputs: Vec<StepInput<T>> = st.iter().map(|(k, e, n)| StepInput { k: *k, eta: e.map(T::of), nu: n.map(T::of) }).collect();
        let mut i = 0usize;
        c.bench_function(&format!("controller_step/{}/{label}", m.id()), |b| {
            b.iter(|| {
                let out = ctrl.step(black_box(&inputs[i % inputs.len()]));
                i += 1;
                black_box(out)
            })
        });
    }
}

fn controller_steps(c: &mut Criterion) {
    bench_step::<f64>(c, "f64");
    bench_step::<f32>(c, "f32");
}

fn plant_step(c: &mut Criterion) {
    let sc = Scenario::load("case1").unwrap();
    let mut plant = sim::build_plant(&sc);
    let u = [40.0, -30.0, 25.0, -10.0, 60.0, 55.0, 50.0, 65.0];
    c.bench_function("plant_rk4_step", |b| {
        b.iter(|| {
            // Keep the state bounded: restart from the initial state now and then.
            if plant.n.is_multiple_of(10_000) {
                plant = sim::build_plant(&sc);
            }
            black_box(plant.step(black_box(&u)))
        })
    });
}

fn case1_run(c: &mut Criterion) {
    let mut g = c.benchmark_group("case1_full_run");
    g.sample_size(20).measurement_time(Duration::from_secs(8));
    for m in Method::ALL {
        let sc = Scenario::load("case1").unwrap().with_method(m);
        g.bench_function(m.id(), |b| {
            b.iter(|| {
                let mut link = InProcess::<f64>::new(&sc).unwrap();
                black_box(sim::run(&sc, &mut link, &mut NoHooks, MissPolicy::default(), &sim::no_clock).unwrap().metrics)
            })
        });
    }
    g.finish();
}

criterion_group!(benches, controller_steps, plant_step, case1_run);
criterion_main!(benches);
