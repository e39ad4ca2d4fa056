//! Exit codes of `plant-sim` (every subcommand) — the one table, so a CI
//! job can gate on them. The README's exit-code table mirrors this one and
//! `tests/cli.rs` checks both agree.
//!
//! | code | constant | meaning |
//! |---:|---|---|
//! | 0 | [`OK`] | the run reached its end within its limits |
//! | 1 | [`FAILURE`] | any other failure (transport error, protocol violation) |
//! | 2 | [`USAGE`] | bad command line: unknown option, value out of range (clap) |
//! | 3 | [`REFUSED`] | the controller refused the configuration, or the handshake disagreed (names the field) |
//! | 4 | [`PEER_DEAD`] | the controller died (killed, crashed, exited early) |
//! | 5 | [`PEER_HUNG`] | the controller is alive but silent longer than `--peer-timeout-ms` |
//! | 6 | [`SCENARIO_REJECTED`] | a scenario or vehicle file (or an override of one) was rejected: file, line, key, reason |
//! | 7 | [`DIVERGED`] | the plant state left its documented bounds or became non-finite |
//! | 8 | [`LIMITS_EXCEEDED`] | the run ended but exceeded `--max-misses` / `--max-failsafe-s` |
//! | 9 | [`RUN_ID_IN_USE`] | another run already uses this run id |
//! | 10 | [`OUTPUT_FAILED`] | an output file could not be written (metrics are written before plots) |
//! | 11 | [`BUDGET_EXCEEDED`] | `plant-sim mcu`: a cost budget of `budgets.toml` was exceeded |
//! | 12 | [`NO_ACKNOWLEDGEMENT`] | no controller acknowledged the configuration in time (the diagnosis says what was seen) |
//! | 13 | [`SERVICE_MISMATCH`] | an iceoryx2 service of the run exists with another static configuration (names the service and the attribute) |
//! | 14 | [`SHM_EXHAUSTED`] | `/dev/shm` has no room for the run's segments (names it and the bytes needed) |
//! | 15 | [`MERGE_REFUSED`] | `merge`: the shards do not belong to one study (another scenario, version or commit; an overlap; missing runs) |
//! | 130 | [`INTERRUPTED_SIGINT`] | interrupted by SIGINT (Ctrl-C); outputs are whole, `"interrupted": true` |
//! | 143 | [`INTERRUPTED_SIGTERM`] | interrupted by SIGTERM; the same |

/// The run reached its end within its limits.
pub const OK: u8 = 0;
/// Any other failure.
pub const FAILURE: u8 = 1;
/// Bad command line (clap's own code).
pub const USAGE: u8 = 2;
/// The controller refused the configuration or the handshake disagreed.
pub const REFUSED: u8 = 3;
/// The controller died.
pub const PEER_DEAD: u8 = 4;
/// The controller hung.
pub const PEER_HUNG: u8 = 5;
/// A scenario or vehicle file was rejected.
pub const SCENARIO_REJECTED: u8 = 6;
/// The plant state diverged.
pub const DIVERGED: u8 = 7;
/// The run exceeded `--max-misses` or `--max-failsafe-s`.
pub const LIMITS_EXCEEDED: u8 = 8;
/// The run id is in use by another run.
pub const RUN_ID_IN_USE: u8 = 9;
/// An output file could not be written.
pub const OUTPUT_FAILED: u8 = 10;
/// `plant-sim mcu`: a budget was exceeded.
pub const BUDGET_EXCEEDED: u8 = 11;
/// No controller acknowledged the configuration in time.
pub const NO_ACKNOWLEDGEMENT: u8 = 12;
/// An iceoryx2 service exists with another static configuration.
pub const SERVICE_MISMATCH: u8 = 13;
/// `/dev/shm` has no room for the run's segments.
pub const SHM_EXHAUSTED: u8 = 14;
/// Shards of a study could not be merged.
pub const MERGE_REFUSED: u8 = 15;
/// Interrupted by SIGINT (128 + 2).
pub const INTERRUPTED_SIGINT: u8 = 130;
/// Interrupted by SIGTERM (128 + 15).
pub const INTERRUPTED_SIGTERM: u8 = 143;

/// Every code with its one-line meaning, in table order (for `--help` texts and tests).
pub const TABLE: [(u8, &str); 18] = [
    (OK, "success: the run reached its end within its limits"),
    (FAILURE, "other failure (transport error, protocol violation)"),
    (USAGE, "bad command line (unknown option, value out of range)"),
    (REFUSED, "the controller refused the configuration, or the handshake disagreed"),
    (PEER_DEAD, "the controller died"),
    (PEER_HUNG, "the controller is alive but silent"),
    (SCENARIO_REJECTED, "a scenario or vehicle file was rejected"),
    (DIVERGED, "the plant state diverged"),
    (LIMITS_EXCEEDED, "the run exceeded --max-misses or --max-failsafe-s"),
    (RUN_ID_IN_USE, "the run id is in use by another run"),
    (OUTPUT_FAILED, "an output file could not be written"),
    (BUDGET_EXCEEDED, "plant-sim mcu: a budget was exceeded"),
    (NO_ACKNOWLEDGEMENT, "no controller acknowledged the configuration in time"),
    (SERVICE_MISMATCH, "an iceoryx2 service of the run has another configuration"),
    (SHM_EXHAUSTED, "/dev/shm has no room for the run's segments"),
    (MERGE_REFUSED, "shards of a study could not be merged"),
    (INTERRUPTED_SIGINT, "interrupted by SIGINT"),
    (INTERRUPTED_SIGTERM, "interrupted by SIGTERM"),
];

/// The one-line meaning of `code` ([`TABLE`]; "unknown" for a code not in it).
pub fn meaning(code: u8) -> &'static str {
    TABLE.iter().find(|(c, _)| *c == code).map_or("unknown", |(_, m)| m)
}

/// The code of a rejected scenario: a value of `--duration-s`, `--seed` or
/// `--method` (an option of its own, not a scenario key) is a usage error
/// (exit 2) naming the option; the file's keys, `--set` and `--link-fault`
/// (scenario keys given on the command line) are exit 6 naming the key.
pub fn of_scenario_error(e: &sim::scenario::ScenarioError) -> u8 {
    match e.option() {
        Some(o) if OPTION_OVERRIDES.contains(&o) => USAGE,
        _ => SCENARIO_REJECTED,
    }
}

/// The scenario overrides that are options of their own (a bad value is exit 2).
pub const OPTION_OVERRIDES: [&str; 6] = ["--duration-s", "--seed", "--method", "--period-us", "--timer-slack-ns", "--warmup-cycles"];
