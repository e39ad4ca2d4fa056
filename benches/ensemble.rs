//! Speed for ensembles (issue 11 item 7): 100 seeds × 3 methods × Case 1 (120 s
//! each, 300 runs), as `plant-sim montecarlo --scenario case1 --runs 100`
//! runs them (rayon over all CPUs), plus the parts one run is made of, to
//! show where the time goes:
//!
//! - `ensemble/case1_100_seeds_3_methods`: the whole ensemble on 2 threads (`--jobs 2`; target < 5 s wall on 2 cores);
//!   before criterion's samples, one pass is timed and printed with the machine's load average;
//! - `parts/plant_120k_rk4_steps`: the plant alone for one run (120 000 RK4 steps, Gauss–Markov current, held command);
//! - `parts/plant_120k_rk4_steps_x4/{alone,sse2_pairs,widest}`: four plants for one run each, stepped one by one,
//!   two per SSE2 register, and at this CPU's widest (four per AVX register) — what `montecarlo` does;
//! - `parts/current_120k_advances`: the current process alone (two normal draws and its velocity per step);
//! - `parts/controller_12k_steps/<method>`: the controller alone for one run (12 000 steps on recorded states).
//!
//! `cargo bench --bench ensemble`

use controller::{Controller, Method, StepInput};
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use sim::current::Current;
use sim::plant::lanes::{step_all, Width};
use sim::scenario::Scenario;
use sim::{self, InProcess, MissPolicy};
use std::time::Duration;

/// Threads of the ensemble (the target's machine has 2 cores).
const JOBS: usize = 2;

fn ensemble(c: &mut Criterion) {
    let sc = Scenario::load("case1").unwrap();
    let load = || std::fs::read_to_string("/proc/loadavg").map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" ")).unwrap_or_else(|_| "?".into());
    let before = load();
    let t0 = std::time::Instant::now();
    let n = plant_sim::montecarlo::run(&sc, 100, &Method::ALL, JOBS, false).unwrap().runs.len();
    let wall = t0.elapsed().as_secs_f64();
    eprintln!("ensemble: {n} seeds x 3 methods, case1, jobs {JOBS}: {wall:.3} s wall (load average before: {before}, after: {})", load());
    let mut g = c.benchmark_group("ensemble");
    g.sample_size(10).measurement_time(Duration::from_secs(60)).warm_up_time(Duration::from_secs(1));
    g.bench_function("case1_100_seeds_3_methods", |b| {
        b.iter(|| black_box(plant_sim::montecarlo::run(&sc, 100, &Method::ALL, JOBS, false).unwrap().runs.len()))
    });
    g.finish();
}

/// States of a whole Case 1 run (every control sample), for the controller-alone bench.
fn states(sc: &Scenario) -> Vec<StepInput<f64>> {
    let mut link = InProcess::<f64>::new(sc).unwrap();
    let mut col = sim::Collect::default();
    sim::run(sc, &mut link, &mut col, MissPolicy::default(), &sim::no_clock).unwrap();
    col.0.iter().map(|s| StepInput { k: s.k, eta: s.eta, nu: s.nu }).collect()
}

fn parts(c: &mut Criterion) {
    let base = Scenario::load("case1").unwrap();
    let mut g = c.benchmark_group("parts");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    let u = [40.0, -30.0, 25.0, -10.0, 60.0, 55.0, 50.0, 65.0];
    g.bench_function("plant_120k_rk4_steps", |b| {
        b.iter(|| {
            let mut plant = sim::build_plant(&base);
            for _ in 0..120_000 {
                black_box(plant.step(black_box(&u)));
            }
            plant.eta
        })
    });
    let four: Vec<_> = (0..4)
        .map(|i| {
            let mut s = base.clone();
            s.seed += i;
            sim::build_plant(&s)
        })
        .collect();
    let us = [u; 4];
    g.bench_function("plant_120k_rk4_steps_x4/alone", |b| {
        b.iter(|| {
            let mut p = four.clone();
            for _ in 0..120_000 {
                for x in p.iter_mut() {
                    black_box(x.step(black_box(&u)));
                }
            }
            p[0].eta
        })
    });
    for (name, width) in [("sse2_pairs", Width::sse2()), ("widest", Width::detect())] {
        g.bench_function(format!("plant_120k_rk4_steps_x4/{name}"), |b| {
            b.iter(|| {
                let mut p = four.clone();
                let mut f = [[0.0; 8]; 4];
                for _ in 0..120_000 {
                    step_all(width, &mut p, black_box(&us), &mut f);
                }
                p[0].eta
            })
        });
    }
    g.bench_function("current_120k_advances", |b| {
        b.iter(|| {
            let mut cur = Current::new(base.current, base.plant_step_s, base.seed);
            let mut acc = 0.0;
            for _ in 0..120_000 {
                cur.advance();
                acc += cur.velocity()[0];
            }
            acc
        })
    });
    for m in Method::ALL {
        let sc = base.clone().with_method(m);
        let inputs = states(&sc);
        g.bench_function(format!("controller_12k_steps/{}", m.id()), |b| {
            b.iter(|| {
                let mut ctrl = Controller::<f64>::new(sc.controller_config()).unwrap();
                for x in &inputs {
                    black_box(ctrl.step(black_box(x)));
                }
            })
        });
    }
    g.finish();
}

criterion_group!(benches, ensemble, parts);
criterion_main!(benches);
