//! # `plant-sim`: the plant an AUV controller is tested against
//!
//! The truth model of an ODIN-class vehicle (SPEC §3), the scenarios of the
//! paper (SPEC §5, §6), the closed loop and what comes out of it (a CSV log,
//! metrics, Table 1).
//!
//! | module | what |
//! |---|---|
//! | [`scenario`] | scenario and vehicle TOML files, validation naming the key |
//! | [`plant`] | body-frame dynamics, RK4, zero-order hold |
//! | [`cpu`] | CPU affinity of the plant and the controller (`--cpu`, `--peer-cpu`) |
//! | [`current`] | the Ornstein–Uhlenbeck (Gauss–Markov) current |
//! | [`fault`] | abrupt / incipient / stuck thruster faults |
//! | [`rng`] | the seeded random source |
//! | [`divergence`] | the plant state checked every sample: a diverging run stops, says when and why |
//! | [`sim`] | the closed loop over a controller [`sim::Link`] |
//! | [`link`] | the plant side of a two-process run over any transport of the seam: handshake, pacing, deadlines, faults, the controller spawner |
//! | [`hil`] | `plant-sim hil` / `serve`: the two-process run, its report and exit codes |
//! | [`jitter`] | `plant-sim jitter`: wake-up lateness, round trip (iceoryx2 busy/event, UDP, UDS), compute time |
//! | [`link_faults`] | the link fault injector (drop, delay, duplicate, reorder, corrupt, freeze) over any port; the `[link]` keys; an in-memory port pair |
//! | [`metrics`] | distance errors, SSCS, chattering, saturation |
//! | [`log`] | `trajectory.csv` |
//! | [`plot`] | `trajectory.png` |
//! | [`report`] | `sim` summaries and the `table1` report |
//! | [`html`] | `plant-sim report`: one self-contained HTML file (Table 1 beside the paper's, claims, figures, scenarios) |
//! | [`exit`] | the exit codes of every subcommand (one table) |
//! | [`out`] | output files that are whole or absent, never written through a symlink |
//! | [`montecarlo`] | `plant-sim montecarlo`: seeds × methods in parallel, statistics and the paper's claims |
//! | [`mcu`] | `plant-sim mcu`: the controller firmware under QEMU, checked against the host, its cost and budgets |
#![warn(missing_docs)]
#![deny(unsafe_code)]

pub mod cpu;
pub mod current;
pub mod divergence;
pub mod exit;
pub mod fault;
pub mod hil;
pub mod html;
pub mod jitter;
pub mod link;
pub mod link_faults;
pub mod log;
pub mod mcu;
pub mod metrics;
pub mod montecarlo;
pub mod out;
pub mod plant;
pub mod plot;
pub mod report;
pub mod rng;
pub mod scenario;
pub mod serial;
pub mod sim;
