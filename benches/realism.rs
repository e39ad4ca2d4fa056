//! Issue 22's speed target: a realistic Case 1 (every sensor channel,
//! thruster dynamics: `plant-sim/scenarios/case1-realistic.toml`) costs at
//! most 1.5× an ideal one. One whole 120 s run each, in process, without a
//! log (what `montecarlo` runs), and the same pair through the ensemble
//! lanes (3 methods × 4 seeds).
//!
//! - `realism/case1_ideal`, `realism/case1_realistic`: one run each;
//! - `realism/ensemble_4_seeds_3_methods/{ideal,realistic}`: `montecarlo::run` on 2 threads.
//!
//! Before criterion's samples, one pass of each is timed and the ratio printed.
//!
//! `cargo bench --bench realism`

use controller::Method;
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use sim::scenario::Scenario;
use sim::{self, InProcess, MissPolicy, NoHooks};
use std::time::{Duration, Instant};

fn scenarios() -> (Scenario, Scenario) {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let real = Scenario::load(root.join("plant-sim/scenarios/case1-realistic.toml").to_str().unwrap()).unwrap();
    (Scenario::load("case1").unwrap(), real)
}

fn one(sc: &Scenario) -> f64 {
    let mut link = InProcess::<f64>::new(sc).unwrap();
    let r = sim::run(sc, &mut link, &mut NoHooks, MissPolicy::default(), &sim::no_clock).unwrap();
    r.metrics.mean_distance_error_m
}

fn realism(c: &mut Criterion) {
    let (ideal, real) = scenarios();
    let time = |sc: &Scenario| {
        let t0 = Instant::now();
        for _ in 0..3 {
            black_box(one(sc));
        }
        t0.elapsed().as_secs_f64() / 3.0
    };
    let (ti, tr) = (time(&ideal), time(&real));
    eprintln!("realism: one Case 1 run: ideal {:.1} ms, realistic {:.1} ms, ratio {:.3}", ti * 1e3, tr * 1e3, tr / ti);
    let mut g = c.benchmark_group("realism");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    g.bench_function("case1_ideal", |b| b.iter(|| black_box(one(&ideal))));
    g.bench_function("case1_realistic", |b| b.iter(|| black_box(one(&real))));
    for (name, sc) in [("ideal", &ideal), ("realistic", &real)] {
        g.bench_function(format!("ensemble_4_seeds_3_methods/{name}"), |b| {
            b.iter(|| black_box(plant_sim::montecarlo::run(sc, 4, &Method::ALL, 2, false).unwrap().runs.len()))
        });
    }
    g.finish();
}

criterion_group!(benches, realism);
criterion_main!(benches);
