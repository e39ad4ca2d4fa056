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
//! - `studies/…` (issue 23): the severity × thruster sweep (11 × 8 points × 4 methods, one seed: 352 runs of 120 s)
//!   beside a `montecarlo` of as many runs (88 seeds × 4 methods), target within 1.2× its wall time; and the
//!   same sweep as 2 shards plus their merge, target within 10 % of the unsharded run's CPU time (one timed
//!   pass each is printed first, CPU time from /proc/self/stat).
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
    eprintln!("ensemble: {n} seeds x {} methods, case1, jobs {JOBS}: {wall:.3} s wall (load average before: {before}, after: {})", Method::ALL.len(), load());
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

/// CPU time of this process so far (user + system, s), from /proc/self/stat.
fn cpu_s() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let f: Vec<&str> = s.rsplit(')').next().unwrap_or("").split_whitespace().collect();
    let t = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok()).unwrap_or(f64::NAN);
    (t(11) + t(12)) / 100.0
}

fn studies(c: &mut Criterion) {
    use plant_sim::sweep::{parse_axis, Plan};
    let axes = || vec![parse_axis("fault[0].severity=0:1:11").unwrap(), parse_axis("fault[0].thruster=1:8:8").unwrap()];
    let plan = Plan::new("case1", &[], axes(), Method::ALL.to_vec(), 1).unwrap();
    let sc = Scenario::load("case1").unwrap();
    let timed = |what: &str, f: &dyn Fn()| {
        let (t0, c0) = (std::time::Instant::now(), cpu_s());
        f();
        let (wall, cpu) = (t0.elapsed().as_secs_f64(), cpu_s() - c0);
        eprintln!("studies: {what}: {wall:.2} s wall, {cpu:.2} s CPU (jobs {JOBS})");
        (wall, cpu)
    };
    let (mc_wall, _) = timed("montecarlo case1, 88 seeds x 4 methods (352 runs)", &|| {
        black_box(plant_sim::montecarlo::run(&sc, 88, &Method::ALL, JOBS, false).unwrap());
    });
    let (sw_wall, sw_cpu) = timed("sweep severity x thruster, 88 points x 4 methods (352 runs)", &|| {
        black_box(plan.run(JOBS, None, false).unwrap());
    });
    let dir = std::env::temp_dir().join(format!("odin-bench-shards-{}", std::process::id()));
    let (_, sh_cpu) = timed("the same sweep as 2 shards + merge (files written and read)", &|| {
        let d: Vec<_> = (1..=2).map(|k| dir.join(format!("s{k}"))).collect();
        for (k, d) in d.iter().enumerate() {
            plan.run(JOBS, Some((k + 1, 2)), false).unwrap().write(d).unwrap();
        }
        plant_sim::merge::merge(&d, &dir.join("merged")).map_err(|e| format!("{e:?}")).unwrap();
    });
    let (_, whole_cpu) = timed("the unsharded sweep with its files", &|| {
        plan.run(JOBS, None, false).unwrap().write(&dir.join("whole")).unwrap();
    });
    let _ = std::fs::remove_dir_all(&dir);
    eprintln!(
        "studies: sweep / montecarlo wall {:.2}x (target <= 1.2); 2 shards + merge / unsharded CPU {:.2}x (target <= 1.1); sweep alone {sw_cpu:.2} s CPU",
        sw_wall / mc_wall,
        sh_cpu / whole_cpu
    );
    let mut g = c.benchmark_group("studies");
    g.sample_size(10).measurement_time(Duration::from_secs(60)).warm_up_time(Duration::from_secs(1));
    g.bench_function("sweep_severity_x_thruster_352_runs", |b| b.iter(|| black_box(plan.run(JOBS, None, false).unwrap().results.len())));
    g.bench_function("montecarlo_88_seeds_4_methods_352_runs", |b| {
        b.iter(|| black_box(plant_sim::montecarlo::run(&sc, 88, &Method::ALL, JOBS, false).unwrap().runs.len()))
    });
    g.finish();
}

criterion_group!(benches, ensemble, parts, studies);
criterion_main!(benches);
