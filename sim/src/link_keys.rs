//! The `[link]` table of a scenario file and its command-line equivalent
//! (`--link-fault KEY=VALUE`, the same keys and values): parsing and
//! validation, naming the key.
//!
//! | key | value | default |
//! |---|---|---|
//! | `seed` | integer ≥ 0 | 0 |
//! | `KIND_DIR_rate` | probability per frame in `[0, 1]` | 0, or 1 when a window (or a delay) is given |
//! | `KIND_DIR_window_s` | `[t0, t1]` (s), `0 ≤ t0 < t1`: only frames with `t0 ≤ t_k < t1` | none (the whole run) |
//! | `delay_DIR_ms` | fixed delay (ms), `0 ≤ d ≤ 60000` | 0 |
//! | `delay_DIR_jitter_ms` | random extra delay, uniform in `[0, j]` (ms), `0 ≤ j ≤ 60000` | 0 |
//! | `corrupt_DIR_mode` | `"bitflip"` or `"nan"` | `"bitflip"` |
//! | `corrupt_DIR_bits` | bit flips per frame, 1..=64 | 1 |
//!
//! `KIND` is one of `drop`, `delay`, `duplicate`, `reorder`, `corrupt`,
//! `freeze`; `DIR` is `state` (plant → controller) or `command`
//! (controller → plant). Example: `drop_command_rate = 0.1`,
//! `delay_state_ms = 20`, `freeze_state_window_s = [5.0, 6.0]`.

use crate::scenario::ScenarioError;
use shared::link_faults::{Corruption, DirFaults, LinkFaults, Trigger};

/// The fault kinds, as the keys spell them.
pub const KINDS: [&str; 6] = ["drop", "delay", "duplicate", "reorder", "corrupt", "freeze"];
/// The directions, as the keys spell them.
pub const DIRS: [&str; 2] = ["state", "command"];

/// Largest delay (ms) either part of a delay may have.
pub const MAX_DELAY_MS: f64 = 60_000.0;

/// Every key the `[link]` table accepts.
pub fn all_keys() -> Vec<String> {
    let mut v = vec!["seed".to_string()];
    for d in DIRS {
        for k in KINDS {
            v.push(format!("{k}_{d}_rate"));
            v.push(format!("{k}_{d}_window_s"));
        }
        v.push(format!("delay_{d}_ms"));
        v.push(format!("delay_{d}_jitter_ms"));
        v.push(format!("corrupt_{d}_mode"));
        v.push(format!("corrupt_{d}_bits"));
    }
    v
}

/// A rejected `[link]` key: the key (without the `link.` prefix) and the reason.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct KeyError {
    /// The key inside `[link]` (`drop_command_rate`); empty for the table itself.
    pub key: String,
    /// What is wrong.
    pub message: String,
}

fn number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(x) => Some(*x),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// Parses the body of a `[link]` table (`drop_command_rate = 0.1` …) as
/// a scenario file would hold it; errors name `link.KEY` in `source`.
pub fn from_toml_str(text: &str, source: &str) -> Result<LinkFaults, ScenarioError> {
    crate::scenario::Scenario::from_str(&format!("[link]\n{text}"), source, None).map(|s| s.link)
}

/// Validates a `[link]` table (the scenario's section converter calls this).
pub fn from_table(t: &toml::Table) -> Result<LinkFaults, KeyError> {
    let known = all_keys();
    for k in t.keys() {
        if !known.iter().any(|n| n == k) {
            return Err(KeyError { key: k.clone(), message: "unknown key (expected seed, KIND_DIR_rate, KIND_DIR_window_s, delay_DIR_ms, delay_DIR_jitter_ms, corrupt_DIR_mode, corrupt_DIR_bits; KIND drop|delay|duplicate|reorder|corrupt|freeze, DIR state|command)".into() });
        }
    }
    let e = |k: &str, m: &str| KeyError { key: k.to_string(), message: m.to_string() };
    let mut out = LinkFaults::default();
    if let Some(v) = t.get("seed") {
        out.seed = match v {
            toml::Value::Integer(i) if *i >= 0 => *i as u64,
            _ => return Err(e("seed", "must be an integer >= 0")),
        };
    }
    let float = |k: &str, lo: f64, hi: f64| -> Result<Option<f64>, KeyError> {
        match t.get(k) {
            None => Ok(None),
            Some(v) => match number(v) {
                Some(x) if x.is_finite() && x >= lo && x <= hi => Ok(Some(x)),
                _ => Err(e(k, &format!("must be a number in [{lo}, {hi}]"))),
            },
        }
    };
    for (di, d) in DIRS.iter().enumerate() {
        let mut f = DirFaults::default();
        let delay_ms = float(&format!("delay_{d}_ms"), 0.0, MAX_DELAY_MS)?;
        let jitter_ms = float(&format!("delay_{d}_jitter_ms"), 0.0, MAX_DELAY_MS)?;
        f.delay_ms = delay_ms.unwrap_or(0.0);
        f.delay_jitter_ms = jitter_ms.unwrap_or(0.0);
        for k in KINDS {
            let rk = format!("{k}_{d}_rate");
            let wk = format!("{k}_{d}_window_s");
            let rate = float(&rk, 0.0, 1.0)?;
            let window = match t.get(&wk) {
                None => None,
                Some(v) => {
                    let xs: Option<Vec<f64>> = v.as_array().map(|a| a.iter().map(number).collect::<Option<Vec<f64>>>()).unwrap_or(None);
                    match xs.as_deref() {
                        Some([a, b]) if a.is_finite() && b.is_finite() && *a >= 0.0 && b > a => Some((*a, *b)),
                        _ => return Err(e(&wk, "must be [t0, t1] in seconds with 0 <= t0 < t1")),
                    }
                }
            };
            // A window alone hits every frame in it; a delay alone delays every frame.
            let implied = window.is_some() || (k == "delay" && (delay_ms.is_some() || jitter_ms.is_some()));
            let trig = Trigger { rate: rate.unwrap_or(if implied { 1.0 } else { 0.0 }), window_s: window };
            if k == "delay" && (rate.is_some() || window.is_some()) && f.delay_ms + f.delay_jitter_ms <= 0.0 {
                let which = if rate.is_some() { rk.as_str() } else { wk.as_str() };
                return Err(e(which, &format!("needs a delay: set delay_{d}_ms and/or delay_{d}_jitter_ms > 0")));
            }
            match k {
                "drop" => f.drop = trig,
                "delay" => f.delay = trig,
                "duplicate" => f.duplicate = trig,
                "reorder" => f.reorder = trig,
                "corrupt" => f.corrupt = trig,
                _ => f.freeze = trig,
            }
        }
        let mk = format!("corrupt_{d}_mode");
        if let Some(v) = t.get(&mk) {
            f.corrupt_mode = match v.as_str() {
                Some("bitflip") => Corruption::Bitflip,
                Some("nan") => Corruption::Nan,
                _ => return Err(e(&mk, "must be \"bitflip\" or \"nan\"")),
            };
        }
        let bk = format!("corrupt_{d}_bits");
        if let Some(v) = t.get(&bk) {
            f.corrupt_bits = match v {
                toml::Value::Integer(i) if (1..=64).contains(i) => *i as u32,
                _ => return Err(e(&bk, "must be an integer in 1..=64")),
            };
            if f.corrupt_mode == Corruption::Nan {
                return Err(e(&bk, &format!("applies to corrupt_{d}_mode = \"bitflip\" only")));
            }
        }
        if di == 0 {
            out.state = f;
        } else {
            out.command = f;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<LinkFaults, ScenarioError> {
        from_toml_str(text, "t.toml")
    }

    #[test]
    fn defaults_are_no_faults() {
        assert_eq!(crate::scenario::Scenario::load("case1").unwrap().link, LinkFaults::default());
        assert!(!parse("").unwrap().any());
        assert!(!parse("seed = 3").unwrap().any());
    }

    #[test]
    fn the_issue_example() {
        let f = parse("seed = 7\ndrop_command_rate = 0.1\ndelay_command_ms = 20\n").unwrap();
        assert_eq!(f.seed, 7);
        assert_eq!(f.command.drop, Trigger::rate(0.1));
        assert_eq!(f.command.delay, Trigger::always());
        assert_eq!(f.command.delay_ms, 20.0);
        assert!(!f.state.any());
    }

    #[test]
    fn windows_and_modes() {
        let f = parse(
            "freeze_state_window_s = [5, 6.5]\ncorrupt_command_rate = 0.5\ncorrupt_command_mode = \"nan\"\ncorrupt_state_bits = 3\ncorrupt_state_rate = 1",
        )
        .unwrap();
        assert_eq!(f.state.freeze, Trigger::window(5.0, 6.5));
        assert_eq!(f.command.corrupt_mode, Corruption::Nan);
        assert_eq!(f.state.corrupt_bits, 3);
    }

    #[test]
    fn errors_name_the_key() {
        let cases = [
            ("drop_comand_rate = 0.1", "link.drop_comand_rate"),
            ("drop_command_rate = 1.5", "link.drop_command_rate"),
            ("drop_command_rate = nan", "link.drop_command_rate"),
            ("drop_command_rate = \"x\"", "link.drop_command_rate"),
            ("seed = -1", "link.seed"),
            ("delay_state_ms = -1", "link.delay_state_ms"),
            ("delay_state_ms = 1e9", "link.delay_state_ms"),
            ("delay_state_rate = 0.5", "link.delay_state_rate"),
            ("reorder_state_window_s = [3, 2]", "link.reorder_state_window_s"),
            ("reorder_state_window_s = [1]", "link.reorder_state_window_s"),
            ("reorder_state_window_s = [-1, 2]", "link.reorder_state_window_s"),
            ("corrupt_state_mode = \"zero\"", "link.corrupt_state_mode"),
            ("corrupt_state_bits = 0", "link.corrupt_state_bits"),
            ("corrupt_state_bits = 65", "link.corrupt_state_bits"),
            ("corrupt_state_mode = \"nan\"\ncorrupt_state_bits = 2", "link.corrupt_state_bits"),
        ];
        for (text, key) in cases {
            let e = parse(text).expect_err(text);
            assert_eq!(e.key, key, "{text}: {e}");
            assert_eq!(e.source, "t.toml");
            assert!(e.to_string().contains(key), "{e}");
        }
    }

    #[test]
    fn command_line_items_override_the_file() {
        let ov = |items: &[&str]| -> Vec<(String, String, String)> {
            items
                .iter()
                .map(|a| {
                    let (k, v) = a.split_once('=').unwrap();
                    (format!("link.{k}"), v.to_string(), format!("--link-fault {a}"))
                })
                .collect()
        };
        let text = "[link]\ndrop_state_rate = 0.2\nseed = 1\n";
        let f = crate::scenario::Scenario::parse(text, "t.toml", None, &ov(&["drop_state_rate=0.5", "freeze_command_window_s=[1,2]"])).unwrap().link;
        assert_eq!(f.state.drop.rate, 0.5);
        assert_eq!(f.seed, 1);
        assert_eq!(f.command.freeze, Trigger::window(1.0, 2.0));
        let e = crate::scenario::Scenario::parse("", "t.toml", None, &ov(&["drop_state_rate=2"])).unwrap_err();
        assert_eq!(e.key, "link.drop_state_rate");
        assert!(e.to_string().contains("--link-fault drop_state_rate=2"), "{e}");
        let e = crate::scenario::Scenario::parse("", "t.toml", None, &ov(&["nope=1"])).unwrap_err();
        assert_eq!(e.key, "link.nope");
    }

    #[test]
    fn every_key_is_accepted() {
        for k in all_keys() {
            let v = if k == "seed" || k.ends_with("_bits") {
                "2".to_string()
            } else if k.ends_with("_mode") {
                "\"bitflip\"".into()
            } else if k.ends_with("_window_s") {
                "[1, 2]".into()
            } else {
                "0.5".into()
            };
            let extra = match k.as_str() {
                "delay_state_rate" | "delay_state_window_s" => "\ndelay_state_ms = 5",
                "delay_command_rate" | "delay_command_window_s" => "\ndelay_command_ms = 5",
                _ => "",
            };
            parse(&format!("{k} = {v}{extra}")).unwrap_or_else(|e| panic!("{k}: {e}"));
        }
    }
}
