//! One measured phase: the closed loop paced on the absolute grid, over a transport of the factory or alone (the empty loop), and what it collects.

use super::*;

// ---------------------------------------------------------------- one phase

/// What one phase measured.
#[derive(Default)]
pub struct PhaseStats {
    /// Actual − planned release (ns).
    pub lateness: Hist,
    /// State stamped → matching command received (ns, plant clock).
    pub round_trip: Hist,
    /// Controller step compute time reported in each command (ns).
    pub compute: Hist,
    /// Measured cycles.
    pub cycles: u64,
    /// Cycles completed after `release + deadline`.
    pub deadline_misses: u64,
    /// Cycles completed after the next planned release.
    pub overruns: u64,
    /// Cycles whose command had not arrived by the deadline (held command applied).
    pub no_command_by_deadline: u64,
    /// Of those, commands that arrived later (their round trip is recorded as seen).
    pub late_commands: u64,
    /// Commands with a non-OK status bit (e.g. saturation), for information.
    pub flagged_commands: u64,
    /// First and last actual release of the measured cycles (ns).
    pub first_release_ns: u64,
    /// Last actual release.
    pub last_release_ns: u64,
    /// Cycles released more than one period late (the loop caught up without skipping).
    pub max_lateness_periods: f64,
}

impl PhaseStats {
    /// Commands never seen.
    pub fn lost_commands(&self, with_peer: bool) -> u64 {
        if with_peer {
            self.cycles - self.round_trip.count()
        } else {
            0
        }
    }
    /// Measured cycles / elapsed time between the first and last release.
    pub fn achieved_rate_hz(&self) -> f64 {
        if self.cycles > 1 && self.last_release_ns > self.first_release_ns {
            (self.cycles - 1) as f64 * 1e9 / (self.last_release_ns - self.first_release_ns) as f64
        } else {
            0.0
        }
    }
}

/// Loop timing parameters.
#[derive(Clone, Copy, Debug)]
pub(super) struct Timing {
    pub(super) period_ns: u64,
    pub(super) deadline_ns: u64,
    pub(super) spin_ns: u64,
    pub(super) cycles: u64,
    pub(super) warmup: u64,
    /// The miss policy `hil --mode realtime` applies (`--hold-misses`).
    pub(super) policy: sim::MissPolicy,
}

impl Timing {
    pub(super) fn options(&self) -> Options {
        Options { mode: Mode::Realtime, period_ns: self.period_ns, deadline_ns: self.deadline_ns, peer_timeout_ns: 2_000_000_000, spin_ns: self.spin_ns }
    }
}

/// The empty loop's link: the same absolute-grid pacing as [`Remote`] in
/// real time and no peer; a wake-up past the deadline is a miss, like a
/// command past it.
pub(super) struct Pacer {
    pub(super) t0_ns: u64,
    pub(super) t: Timing,
    pub(super) timing: ExchangeTiming,
}

impl sim::Link for Pacer {
    fn exchange(&mut self, st: &StateFrame) -> Result<Option<CommandFrame>, sim::LinkError> {
        let release = self.t0_ns + st.seq * self.t.period_ns;
        wait_until_ns(release, self.t.spin_ns);
        let late = now_ns() as i64 - release as i64;
        self.timing = ExchangeTiming { release_lateness_us: Some(late as f64 / 1e3), ..Default::default() };
        Ok((late <= self.t.deadline_ns as i64).then(|| CommandFrame { seq: st.seq, ..Default::default() }))
    }
    fn timing(&self) -> ExchangeTiming {
        self.timing
    }
}

/// Collects a phase's statistics from the closed loop's samples, skipping
/// the warm-up cycles.
pub(super) struct Collector {
    pub(super) t0_ns: u64,
    pub(super) t: Timing,
    pub(super) ps: PhaseStats,
}

impl sim::Hooks for Collector {
    fn before_sample(&mut self, k: u64) {
        // Sample k−1's work (exchange, plant step, logging) ran past k's release.
        if k > self.t.warmup && now_ns() > self.t0_ns + k * self.t.period_ns {
            self.ps.overruns += 1;
        }
    }
    fn sample(&mut self, s: &sim::Sample) -> std::io::Result<()> {
        if s.k < self.t.warmup {
            return Ok(());
        }
        let ps = &mut self.ps;
        let late_ns = (s.timing.release_lateness_us.unwrap_or(0.0) * 1e3).max(0.0) as u64;
        ps.lateness.record(late_ns);
        ps.max_lateness_periods = ps.max_lateness_periods.max(late_ns as f64 / self.t.period_ns as f64);
        let woke = self.t0_ns + s.k * self.t.period_ns + late_ns;
        if ps.cycles == 0 {
            ps.first_release_ns = woke;
        }
        ps.last_release_ns = woke;
        ps.cycles += 1;
        if let Some(rt) = s.timing.round_trip_us {
            ps.round_trip.record((rt * 1e3).round() as u64);
        }
        if let Some(c) = s.timing.compute_ns {
            ps.compute.record(c);
        }
        // Commands of earlier samples, later still (timed as seen: an upper
        // bound). Each was a miss of its own sample, not yet timed.
        let n = (s.timing.earlier_seen as usize).min(sim::EARLIER);
        for e in s.timing.earlier[..n].iter().filter(|e| e.seq >= self.t.warmup) {
            ps.round_trip.record(e.round_trip_ns);
            ps.compute.record(e.compute_ns);
            ps.late_commands += 1;
        }
        match s.link {
            sim::LinkState::Fresh => {
                if s.status != 0 {
                    ps.flagged_commands += 1;
                }
            }
            _ => {
                ps.deadline_misses += 1;
                ps.no_command_by_deadline += 1;
                // Its own command came after the deadline (the sample may be
                // held or already failsafe, by the count of misses before it).
                if s.timing.late {
                    ps.late_commands += 1;
                }
            }
        }
        Ok(())
    }
}

/// One phase: `hil --mode realtime`'s closed loop ([`sim::run`]) over `link`
/// with its miss policy, the statistics taken from its samples.
pub(super) fn run_phase(sc: &Scenario, t: Timing, t0_ns: u64, link: &mut dyn sim::Link) -> Result<PhaseStats, String> {
    let mut hooks = Collector { t0_ns, t, ps: PhaseStats::default() };
    let r = sim::run(sc, link, &mut hooks, t.policy, &now_ns).map_err(|e| e.to_string())?;
    if let Some((k, e)) = r.aborted {
        return Err(format!("{e} at cycle {k}"));
    }
    if let Some(d) = r.diverged {
        return Err(format!("the plant diverged: {d}"));
    }
    Ok(hooks.ps)
}

/// The empty loop: pacing alone, no peer.
pub(super) fn empty_phase(a: &Ctx) -> Result<PhaseStats, String> {
    let t0_ns = now_ns() + 20_000_000;
    run_phase(&a.sc, a.t, t0_ns, &mut Pacer { t0_ns, t: a.t, timing: ExchangeTiming::default() })
}

// ---------------------------------------------------------------- peers

/// The phases of a run, in order (`None`: the empty loop): iceoryx2 in the
/// wake-up modes `wait` asks for (`busy`, `event`, else both), then, with
/// `baselines`, every other transport the factory opens by itself, waiting
/// with `socket_wait`.
pub fn plan(wait: &str, baselines: bool, socket_wait: Wait) -> Vec<Option<Phase>> {
    let mut plan: Vec<Option<Phase>> = vec![None];
    let iox = |wait| Some(Phase { transport: Transport::Iceoryx2, wait });
    match wait {
        "busy" => plan.push(iox(Wait::Busy)),
        "event" => plan.push(iox(Wait::Event)),
        _ => plan.extend([iox(Wait::Busy), iox(Wait::Event)]),
    }
    if baselines {
        let others = Transport::ALL.into_iter().filter(|t| t.opens_alone() && *t != Transport::Iceoryx2);
        plan.extend(others.map(|transport| Some(Phase { transport, wait: socket_wait })));
    }
    plan
}

/// A phase over `ph.transport`, opened by the factory: a fresh run id, the
/// datagram and Zenoh sockets on `--bind-host`.
pub(super) fn transport_phase(a: &Ctx, ph: Phase) -> Result<PhaseStats, String> {
    let mut spec = PlantSpec::new(ph.transport, link::ipc::new_run_id(), ph.wait);
    match ph.transport {
        Transport::Udp => spec.bind = Some(format!("{}:0", a.bind_host)),
        Transport::Zenoh => {
            let port = free_tcp_port(&a.bind_host).map_err(|e| format!("no free TCP port on {}: {e}", a.bind_host))?;
            spec.listen = vec![format!("tcp/{}:{port}", a.bind_host)];
        }
        _ => {}
    }
    let port = link::factory::open_plant(spec).map_err(|e| e.to_string())?;
    port_phase(a, port, ph.wait)
}

/// One measured phase over `port`: the same spawner, handshake, link and
/// miss policy as `hil --mode realtime`.
pub(super) fn port_phase<P: PlantPort>(a: &Ctx, port: P, wait: Wait) -> Result<PhaseStats, String> {
    let args = crate::hil::controller_args(&port, &a.precision);
    let child = Spawned::start_for(&a.bin, &args, &port)?;
    let samples = (a.t.warmup + a.t.cycles) as usize;
    let mut remote = Remote::start(port, a.t.options(), a.frame(wait), Some(child), Duration::from_secs(10), samples).map_err(|e| e.to_string())?;
    a.place_peer(remote.controller_pid());
    let t0_ns = remote.release_ns(0);
    let r = run_phase(&a.sc, a.t, t0_ns, &mut remote);
    let st = remote.finish(if r.is_err() { Duration::ZERO } else { Duration::from_secs(2) });
    check_exit(r, st)
}

pub(super) fn check_exit(r: Result<PhaseStats, String>, st: Option<ExitStatus>) -> Result<PhaseStats, String> {
    match (r, st) {
        (Err(e), st) => Err(match st {
            Some(s) => format!("{e}; controller {s}"),
            None => e,
        }),
        (Ok(_), Some(s)) if !s.success() => Err(format!("the controller ended badly ({s})")),
        (Ok(p), _) => Ok(p),
    }
}
