//! Speed for ensembles (issue 11 item 7) without giving up bit-identical
//! results: every shortcut the fast paths take is checked here against the
//! plain computation, and the nine full runs (Cases 1–3 × 3 methods) against
//! the trajectory checksums of the code before the speed work.

use controller::Method;
use odin_ftc::{builtin, cut_to_ideal_columns, run_to_csv, short_scenario, TempDir, IDEAL_HEADER};
use sim::current::{Current, CurrentSpec, Tape};
use sim::{self, Collect, InProcess, MissPolicy};

/// FNV-1a (64 bit) of a byte string.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ *b as u64).wrapping_mul(0x0000_0100_0000_01b3))
}

/// `trajectory.csv` of main 327ebd0 (before the speed work), as
/// `plant-sim sim --scenario CASE --method M --out D` wrote it: length and FNV-1a.
/// (`python3 -c` over the files, with the FNV-1a above.) Computed over the
/// file cut back to those columns ([`cut_to_ideal_columns`]): the columns
/// issue 22 appends change no byte of these.
const BEFORE: [(&str, &str, usize, u64); 9] = [
    ("case1", "fteso-ftc-pam", 9562934, 0x8ed057e7c8170eb7),
    ("case1", "fteso-ftc", 9610164, 0x988021f891c02d92),
    ("case1", "li2019", 9465670, 0xf4ea1849bf4a21b1),
    ("case2", "fteso-ftc-pam", 9523883, 0xb3cb018fb4b8e3c6),
    ("case2", "fteso-ftc", 9546076, 0x4d775ef9ee6473b9),
    ("case2", "li2019", 9448668, 0x6306162bfc32c452),
    ("case3", "fteso-ftc-pam", 9660209, 0xf0946143cfb47f4f),
    ("case3", "fteso-ftc", 9709492, 0x0e5f0ee720a51107),
    ("case3", "li2019", 9527306, 0xe3e65489beb68103),
];

#[test]
fn full_runs_are_bit_identical_to_before_the_speed_work() {
    let dir = TempDir::new("ensemble-bits");
    let mut bad = Vec::new();
    for (case, method, len, hash) in BEFORE {
        let sc = builtin(case).with_method(Method::from_id(method).expect("method id"));
        let p = dir.path().join(format!("{case}-{method}.csv"));
        run_to_csv(&sc, &p);
        let bytes = cut_to_ideal_columns(&std::fs::read(&p).expect("read csv"));
        if (bytes.len(), fnv1a(&bytes)) != (len, hash) {
            bad.push(format!("{case} {method}: {} bytes, FNV-1a {:#018x} (before: {len}, {hash:#018x})", bytes.len(), fnv1a(&bytes)));
        }
    }
    assert!(bad.is_empty(), "trajectories changed:\n{}", bad.join("\n"));
}

#[test]
fn the_checksums_cut_is_exactly_the_ideal_header() {
    // The cut of a real file: its header is today's 46 columns, byte for
    // byte, and every row keeps 46 fields (the checksums above guard them).
    let dir = TempDir::new("ensemble-cut");
    let p = dir.path().join("t.csv");
    run_to_csv(&short_scenario(0.5, ""), &p);
    let whole = std::fs::read(&p).expect("read csv");
    let cut = String::from_utf8(cut_to_ideal_columns(&whole)).expect("utf-8");
    assert_eq!(cut.lines().next(), Some(IDEAL_HEADER));
    assert_eq!(IDEAL_HEADER.split(',').count(), 46);
    assert!(cut.ends_with('\n') && cut.lines().count() == 51, "{} lines", cut.lines().count());
    for (w, c) in String::from_utf8(whole).unwrap().lines().zip(cut.lines()) {
        assert_eq!(c.split(',').count(), 46, "{c}");
        assert!(w == c || w.starts_with(&format!("{c},")), "a cut row is not the start of its row:\n{w}\n{c}");
    }
}

fn gauss_markov() -> CurrentSpec {
    builtin("case1").current
}

/// The bits of a current's observable state.
fn bits(c: &Current) -> [u64; 5] {
    let v = c.velocity();
    [c.speed.to_bits(), c.beta_deg.to_bits(), v[0].to_bits(), v[1].to_bits(), v[2].to_bits()]
}

#[test]
fn a_replayed_tape_is_the_live_current_bit_for_bit_and_continues_past_its_end() {
    let spec = gauss_markov();
    assert!(matches!(spec, CurrentSpec::GaussMarkov { .. }));
    for seed in [1, 2, 77] {
        let tape = Tape::record(spec, 0.001, seed, 500);
        assert_eq!(tape.steps(), 500);
        let mut live = Current::new(spec, 0.001, seed);
        let mut replay = tape.replay();
        let mut other = tape.replay(); // two replays of one tape are independent
        for step in 0..1200 {
            assert_eq!(bits(&replay), bits(&live), "seed {seed}, step {step}");
            assert_eq!(bits(&other), bits(&live), "seed {seed}, step {step}");
            live.advance();
            replay.advance();
            other.advance();
        }
    }
    // Another seed gives another process (the tape is not a constant).
    let (mut a, mut b) = (Tape::record(spec, 0.001, 1, 10).replay(), Tape::record(spec, 0.001, 2, 10).replay());
    a.advance();
    b.advance();
    assert_ne!(bits(&a), bits(&b));
}

#[test]
fn libm_sincos_is_its_sin_and_cos_bit_for_bit() {
    // The current (Box–Muller and its direction) uses one sincos where the
    // code before used sin and cos: same kernels after the same reduction.
    let mut x = 1.0e-12f64;
    let mut n = 0;
    while x < 1.0e6 {
        for v in [x, -x, x * (1.0 + f64::EPSILON), f64::from_bits(x.to_bits() - 1)] {
            let (s, c) = libm::sincos(v);
            assert_eq!((s.to_bits(), c.to_bits()), (libm::sin(v).to_bits(), libm::cos(v).to_bits()), "x = {v:e}");
            n += 1;
        }
        x *= 1.000_37;
    }
    for v in [0.0, -0.0, 2.0f64.powi(-26), 2.0f64.powi(-27) * 1.5, f64::INFINITY, f64::MIN_POSITIVE] {
        let (s, c) = libm::sincos(v);
        assert_eq!((s.to_bits(), c.to_bits()), (libm::sin(v).to_bits(), libm::cos(v).to_bits()), "x = {v:e}");
    }
    assert!(n > 100_000);
}

#[test]
fn the_ensemble_gives_each_run_the_metrics_of_a_run_of_its_own() {
    // montecarlo replays one recorded current to every method of a seed and
    // skips the truth z2 nobody logs; a run on its own draws its current and
    // computes everything (Collect wants the truth).
    let base =
        short_scenario(4.0, "seed = 40\n[current]\nkind = \"gauss-markov\"\n[[fault]]\nthruster = 1\nkind = \"abrupt\"\nstart_s = 1.0\nseverity = 0.3\n");
    // 5 seeds: a group of four (twelve plants, three AVX quads or six SSE2
    // pairs) and a group of one (three plants: a pair and one alone).
    let ens = plant_sim::montecarlo::run(&base, 5, &Method::ALL, 2, false).expect("ensemble");
    for (i, row) in ens.runs.iter().enumerate() {
        for (j, m) in ens.methods.iter().enumerate() {
            let mut sc = base.clone().with_method(*m);
            sc.seed = base.seed + i as u64;
            let mut link = InProcess::<f64>::new(&sc).expect("controller");
            let mut col = Collect::default();
            let alone = sim::run(&sc, &mut link, &mut col, MissPolicy::default(), &sim::no_clock).expect("run");
            assert!(col.0.iter().all(|s| s.z2true.iter().all(|x| x.is_finite())), "a logged run has its truth");
            assert_eq!(format!("{:?}", row[j]), format!("{:?}", alone.metrics), "seed {} {}", sc.seed, m.id());
        }
    }
    // and the seeds differ (the tape is per seed)
    assert_ne!(format!("{:?}", ens.runs[0][0]), format!("{:?}", ens.runs[1][0]));
}

/// A link that answers like the controller in this process until sample
/// `fail_at`, then fails (a run that stops while the others go on).
struct FailsAt(InProcess<f64>, u64);
impl sim::Link for FailsAt {
    fn exchange(&mut self, st: &shared::frame::StateFrame) -> Result<Option<shared::frame::CommandFrame>, sim::LinkError> {
        if st.seq >= self.1 {
            return Err(sim::LinkError::Other(format!("failed at {}", st.seq)));
        }
        self.0.exchange(st)
    }
}

#[test]
fn runs_stepped_together_are_each_run_alone_also_when_some_stop_early() {
    // Seven runs of three methods and seeds, in lanes; runs 2 and 5 stop
    // early (their link fails), the others go to the end.
    let base = short_scenario(3.0, "seed = 7\n[current]\nkind = \"gauss-markov\"\n[[fault]]\nthruster = 3\nkind = \"abrupt\"\nstart_s = 0.5\nseverity = 0.5\n");
    let fail = |l: usize| {
        if l == 2 {
            40
        } else if l == 5 {
            1
        } else {
            u64::MAX
        }
    };
    let scs: Vec<_> = (0..7)
        .map(|l| {
            let mut s = base.clone().with_method(Method::ALL[l % 3]);
            s.seed = base.seed + l as u64;
            s
        })
        .collect();
    let link = |l: usize| FailsAt(InProcess::<f64>::new(&scs[l]).expect("controller"), fail(l));
    let mut links: Vec<FailsAt> = (0..7).map(link).collect();
    let mut hooks: Vec<Collect> = (0..7).map(|_| Collect::default()).collect();
    let plants = scs.iter().map(sim::build_plant).collect();
    let together = {
        let mut l: Vec<&mut dyn sim::Link> = links.iter_mut().map(|x| x as &mut dyn sim::Link).collect();
        let mut h: Vec<&mut dyn sim::Hooks> = hooks.iter_mut().map(|x| x as &mut dyn sim::Hooks).collect();
        sim::run_lanes(&scs, plants, &mut l, &mut h, MissPolicy::default()).expect("lanes")
    };
    for (l, sc) in scs.iter().enumerate() {
        let mut col = Collect::default();
        let alone = sim::run(sc, &mut link(l), &mut col, MissPolicy::default(), &sim::no_clock).expect("run");
        let r = &together[l];
        assert_eq!(format!("{:?}", r.metrics), format!("{:?}", alone.metrics), "run {l}");
        assert_eq!(r.aborted.as_ref().map(|a| a.0), alone.aborted.as_ref().map(|a| a.0), "run {l}");
        assert_eq!(hooks[l].0, col.0, "run {l}: every sample, truth included");
    }
    assert_eq!(together[2].aborted.as_ref().map(|a| a.0), Some(40));
    assert_eq!(together[0].metrics.samples, base.samples());
    // and runs of different vehicles are refused, not stepped as one
    let mut other = scs[0].clone();
    other.vehicle.params.mass *= 1.01;
    let mut l0 = link(0);
    let mut l1 = link(1);
    let mut h0 = Collect::default();
    let mut h1 = Collect::default();
    let r = sim::run_lanes(
        &[scs[0].clone(), other.clone()],
        vec![sim::build_plant(&scs[0]), sim::build_plant(&other)],
        &mut [&mut l0, &mut l1],
        &mut [&mut h0, &mut h1],
        MissPolicy::default(),
    );
    assert!(r.is_err_and(|e| e.to_string().contains("vehicle")));
}
