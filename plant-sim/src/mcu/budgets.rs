//! **Budgets**: `controller/firmware/budgets.toml` and the checks `plant-sim
//! mcu` enforces (CI runs it): bit-exactness against the host, SysTick's
//! instructions per tick (the row's [`Target::insns_per_tick`]), and every
//! run's flash, stack and instructions per step, from its budget
//! `[<target key>.<f32|f64>]`. A run without a budget is a violation, as is
//! a method without an instruction budget: what is not checked does not pass.

use super::qemu::VariantRun;
use super::{variants, Precision, Target, Variant, TARGETS};
use controller::Method;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// `controller/firmware/budgets.toml`.
#[derive(Debug, Deserialize)]
pub struct Budgets {
    /// Largest |u_MCU − u_host| (N) accepted in any build; 0 means bit-exact
    /// (every output, `u`, `ẑ2` and status, has the host's bits).
    pub max_abs_diff_vs_host_n: f64,
    /// Per [`Target::key`] (`[m4f.f32]`, `[m7.f64]`, …).
    #[serde(flatten)]
    pub targets: BTreeMap<String, TargetBudgets>,
}

/// The budgets of one target, per precision (`[<key>.f32]`, `[<key>.f64]`).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetBudgets {
    /// `fw-f32` on this target.
    pub f32: Option<Budget>,
    /// `fw-f64` on this target.
    pub f64: Option<Budget>,
}

/// Budgets of one firmware binary on one target.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Budget {
    /// Flash of the firmware proper (recording excluded), bytes.
    pub flash_bytes: u64,
    /// Stack high-water mark, bytes.
    pub stack_bytes: u64,
    /// Max instructions of one controller step, per method id: every method
    /// of the table needs one (a method without one is a violation).
    pub instructions_per_step_max: BTreeMap<String, f64>,
}

impl Budgets {
    /// The budget of target `key` in precision `p`, if `budgets.toml` has one.
    pub fn budget(&self, key: &str, p: Precision) -> Option<&Budget> {
        let t = self.targets.get(key)?;
        match p {
            Precision::F32 => t.f32.as_ref(),
            Precision::F64 => t.f64.as_ref(),
        }
    }

    /// The budget of a run.
    pub fn of(&self, v: &Variant) -> Option<&Budget> {
        self.budget(v.target.key, v.precision)
    }

    /// The production build's (f32 on the Cortex-M4F).
    pub fn production(&self) -> Option<&Budget> {
        self.budget(super::M4F.key, Precision::F32)
    }
}

/// Parses the text of a budget file (`what` names it in errors): every
/// target key must be a row of [`TARGETS`] and every method id a method.
pub fn parse_budgets(text: &str, what: &str) -> Result<Budgets, String> {
    // Every table is a target's: said by name before serde's field errors.
    let raw: toml::Table = toml::from_str(text).map_err(|e| format!("{what}: {e}"))?;
    for key in raw.keys().filter(|k| *k != "max_abs_diff_vs_host_n") {
        if !TARGETS.iter().any(|t: &Target| t.key == key) {
            let keys: Vec<&str> = TARGETS.iter().map(|t| t.key).collect();
            return Err(format!("{what}: `{key}` is not a target (TARGETS: {}); a budget is a table `[<target>.f32]` or `[<target>.f64]`", keys.join(", ")));
        }
    }
    let b: Budgets = toml::from_str(text).map_err(|e| format!("{what}: {e}"))?;
    for (key, t) in &b.targets {
        for (p, b) in [(Precision::F32, &t.f32), (Precision::F64, &t.f64)] {
            for k in b.iter().flat_map(|b| b.instructions_per_step_max.keys()) {
                if Method::from_id(k).is_none() {
                    return Err(format!("{what}: {key}.{}.instructions_per_step_max: unknown method `{k}`", p.id()));
                }
            }
        }
    }
    Ok(b)
}

/// Reads the budget file.
pub fn load_budgets(fw: &Path) -> Result<Budgets, String> {
    let p = fw.join("budgets.toml");
    let text = std::fs::read_to_string(&p).map_err(|e| format!("cannot read {}: {e}", p.display()))?;
    parse_budgets(&text, &p.display().to_string())
}

/// Every budget and host-comparison violation of a run (empty: all good).
pub fn violations(budgets: &Budgets, runs: &BTreeMap<String, VariantRun>) -> Vec<String> {
    violations_of(budgets, &variants(), runs)
}

/// The same for the runs `vs` (a table of targets × precisions).
pub fn violations_of(budgets: &Budgets, vs: &[Variant], runs: &BTreeMap<String, VariantRun>) -> Vec<String> {
    let mut out = Vec::new();
    let tol = budgets.max_abs_diff_vs_host_n;
    for v in vs {
        let (key, label) = (v.key(), v.label());
        let Some(r) = runs.get(&key) else {
            out.push(format!("{label}: did not run"));
            continue;
        };
        let want = v.target.insns_per_tick as f64;
        if (r.insns_per_tick - want).abs() > 1e-9 {
            out.push(format!(
                "{label}: SysTick counted {} instructions per tick, expected {want} under -icount shift=0 on {} ({} Hz SysTick)",
                r.insns_per_tick, v.target.qemu_machine, v.target.board.systick_hz
            ));
        }
        for (id, m) in &r.methods {
            let ok = if tol == 0.0 { m.bit_exact() } else { m.max_abs_diff_u <= tol && m.status_mismatches == 0 };
            if !ok {
                out.push(format!(
                    "{label} {id}: commands differ from the host's {} controller: max |Δu| = {:e} N (tolerance {tol:e}), {} outputs and {} status words differ",
                    v.precision.id(),
                    m.max_abs_diff_u,
                    m.mismatches,
                    m.status_mismatches
                ));
            }
        }
        let table = format!("[{}.{}]", v.target.key, v.precision.id());
        // A run without a budget is not checked, so it does not pass.
        let Some(b) = budgets.of(v) else {
            out.push(format!("{label}: no budget (budgets.toml has no {table})"));
            continue;
        };
        if r.sizes.flash > b.flash_bytes {
            out.push(format!("{label}: flash {} B > budget {} B ({table})", r.sizes.flash, b.flash_bytes));
        }
        for (id, m) in &r.methods {
            if m.stack_bytes > b.stack_bytes {
                out.push(format!("{label} {id}: stack {} B > budget {} B ({table})", m.stack_bytes, b.stack_bytes));
            }
            match b.instructions_per_step_max.get(id) {
                Some(&lim) if m.insns_max > lim => out.push(format!("{label} {id}: {} instructions in the longest step > budget {lim} ({table})", m.insns_max)),
                Some(_) => {}
                // A method of the table that ran without a budget is not checked, so it does not pass.
                None => out.push(format!("{label} {id}: no instruction budget (budgets.toml has no {table} instructions_per_step_max.{id})")),
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mcu::{Board, MethodRun, Sizes, MPS2};

    /// Every run of `vs` ran every method of the table, well within `budgets(…, 1000.0)`.
    fn runs_of(vs: &[Variant], insns_per_tick: f64) -> BTreeMap<String, VariantRun> {
        let run = MethodRun { steps: 10, insns_mean: 100.0, insns_max: 200.0, insns_min: 50.0, stack_bytes: 1000, hash_equal: true, ..Default::default() };
        vs.iter()
            .map(|v| {
                let methods = Method::ALL.iter().map(|m| (m.id().to_string(), run.clone())).collect();
                let sizes = Sizes { flash: 1000, ram: 100, replay: 0 };
                (v.key(), VariantRun { sizes, insns_per_tick, cyccnt_calib: 0, controller_bytes: 500, methods, wall_s: 0.1, machine: v.target.qemu_machine })
            })
            .collect()
    }

    fn runs() -> BTreeMap<String, VariantRun> {
        runs_of(&variants(), 40.0)
    }

    fn budget(ids: &[&str], insns: f64) -> Budget {
        Budget { flash_bytes: 4096, stack_bytes: 4096, instructions_per_step_max: ids.iter().map(|k| (k.to_string(), insns)).collect() }
    }

    /// A budget for every run of the table except those in `without`.
    fn budgets(ids: &[&str], insns: f64, without: &[&str]) -> Budgets {
        let mut targets = BTreeMap::new();
        for t in &TARGETS {
            let one = |p: Precision| (!without.contains(&format!("{}_{}", p.id(), t.key).as_str())).then(|| budget(ids, insns));
            targets.insert(t.key.to_string(), TargetBudgets { f32: one(Precision::F32), f64: one(Precision::F64) });
        }
        Budgets { max_abs_diff_vs_host_n: 0.0, targets }
    }

    fn all() -> Vec<&'static str> {
        Method::ALL.iter().map(|m| m.id()).collect()
    }

    #[test]
    fn a_method_without_an_instruction_budget_is_a_violation() {
        assert_eq!(violations(&budgets(&all(), 1000.0, &[]), &runs()), Vec::<String>::new());
        // li2019 ran but budgets.toml gives it no budget: a failed check, not a pass (in every run).
        let v = violations(&budgets(&["fteso-ftc-pam", "fteso-ftc", "pd"], 1000.0, &[]), &runs());
        assert_eq!(v.len(), variants().len(), "{v:?}");
        assert!(v.iter().all(|v| v.contains(" li2019: no instruction budget")), "{v:?}");
        // Over budget is one too, per method and run.
        assert_eq!(violations(&budgets(&all(), 150.0, &[]), &runs()).len(), Method::ALL.len() * variants().len());
    }

    #[test]
    fn a_run_without_a_budget_is_a_violation() {
        // The M7's f64 build ran, but budgets.toml has no [m7.f64]: not a pass.
        let v = violations(&budgets(&all(), 1000.0, &["f64_m7"]), &runs());
        assert_eq!(v, vec!["f64, Cortex-M7 (DP FPU): no budget (budgets.toml has no [m7.f64])".to_string()]);
        // Nor a target without any table.
        let mut b = budgets(&all(), 1000.0, &[]);
        b.targets.remove("m7");
        assert_eq!(violations(&b, &runs()).len(), 2);
    }

    #[test]
    fn every_run_is_held_to_its_own_budget() {
        // Not only the production build: the f64 M4F build's flash and stack,
        // and the M7's step, are checked against their rows of budgets.toml.
        let mut r = runs();
        r.get_mut("f64_m4f").unwrap().sizes.flash = 5000;
        r.get_mut("f32_m7").unwrap().methods.get_mut("fteso-ftc").unwrap().insns_max = 1001.0;
        r.get_mut("f64_m7").unwrap().methods.get_mut("li2019").unwrap().stack_bytes = 4097;
        let v = violations(&budgets(&all(), 1000.0, &[]), &r);
        assert_eq!(
            v,
            vec![
                "f64, Cortex-M4F (soft-float): flash 5000 B > budget 4096 B ([m4f.f64])".to_string(),
                "f32, Cortex-M7 (DP FPU build) fteso-ftc: 1001 instructions in the longest step > budget 1000 ([m7.f32])".to_string(),
                "f64, Cortex-M7 (DP FPU) li2019: stack 4097 B > budget 4096 B ([m7.f64])".to_string(),
            ]
        );
        // A run of the table that did not report is a violation, not a pass.
        let mut r = runs();
        r.remove("f32_m7");
        assert_eq!(violations(&budgets(&all(), 1000.0, &[]), &r), vec!["f32, Cortex-M7 (DP FPU build): did not run".to_string()]);
    }

    #[test]
    fn instructions_per_tick_come_from_the_row() {
        // A board whose SysTick runs at 12.5 MHz: 80 instructions a tick under -icount shift=0.
        static SLOW: Board = Board { name: "slow", systick_hz: 12_500_000, ..MPS2 };
        static ROWS: [Target; 1] = [Target { key: "slow", insns_per_tick: 80, board: &SLOW, ..TARGETS[0] }];
        let vs = crate::mcu::variants_of(&ROWS);
        let mut b = budgets(&all(), 1000.0, &[]);
        b.targets.insert("slow".into(), TargetBudgets { f32: Some(budget(&all(), 1000.0)), f64: Some(budget(&all(), 1000.0)) });
        assert_eq!(violations_of(&b, &vs, &runs_of(&vs, 80.0)), Vec::<String>::new());
        let v = violations_of(&b, &vs, &runs_of(&vs, 40.0));
        assert_eq!(v.len(), 2, "{v:?}");
        assert!(v[0].contains("SysTick counted 40 instructions per tick, expected 80"), "{v:?}");
    }

    #[test]
    fn budgets_are_keyed_by_target_and_precision() {
        let ok = "max_abs_diff_vs_host_n = 0.0\n[m7.f64]\nflash_bytes = 1\nstack_bytes = 2\n[m7.f64.instructions_per_step_max]\nli2019 = 3.0\n";
        let b = parse_budgets(ok, "t").unwrap();
        assert_eq!(b.budget("m7", Precision::F64).unwrap().instructions_per_step_max["li2019"], 3.0);
        assert!(b.budget("m7", Precision::F32).is_none() && b.budget("m4f", Precision::F64).is_none() && b.production().is_none());
        // The pre-table form `[m4f_f32]` names no target: refused, saying what a budget is.
        let old = "max_abs_diff_vs_host_n = 0.0\n[m4f_f32]\nflash_bytes = 1\nstack_bytes = 2\n[m4f_f32.instructions_per_step_max]\nli2019 = 3.0\n";
        let e = parse_budgets(old, "t").unwrap_err();
        assert!(e.contains("`m4f_f32` is not a target") && e.contains("[<target>.f32]"), "{e}");
        assert!(parse_budgets(&ok.replace("li2019", "nope"), "t").unwrap_err().contains("m7.f64.instructions_per_step_max: unknown method `nope`"));
        assert!(parse_budgets(&ok.replace("[m7.f64]", "[m7.f16]").replace("m7.f64.", "m7.f16."), "t").is_err());
    }
}
