//! The scenario parser on any bytes: a scenario or an error, never a panic;
//! an accepted scenario stays inside the documented resource bounds, and an
//! error prints without control characters (docs/scenario.md).
#![no_main]

use libfuzzer_sys::fuzz_target;
use sim::scenario::{Scenario, MAX_PLANT_STEPS, MAX_SAMPLES};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    match Scenario::from_str(text, "fuzz.toml", None) {
        Ok(sc) => {
            assert!(sc.samples() <= MAX_SAMPLES, "accepted {} control samples", sc.samples());
            assert!(sc.samples() * sc.substeps() <= MAX_PLANT_STEPS, "accepted {} plant steps", sc.samples() * sc.substeps());
            // The resolved text reads back to the same scenario.
            // Same source name: the resolved text names its source in its header comment.
            let again = Scenario::from_str(&sc.to_toml(), "fuzz.toml", None).expect("the resolved scenario is rejected");
            assert_eq!(again.to_toml(), sc.to_toml());
        }
        Err(e) => {
            let msg = e.to_string();
            assert!(!msg.chars().any(|c| c.is_control() && c != '\n'), "control character in {msg:?}");
        }
    }
});
