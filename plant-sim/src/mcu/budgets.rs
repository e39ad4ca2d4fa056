//! **Budgets**: `controller/firmware/budgets.toml` and the checks `plant-sim
//! mcu` enforces (CI runs it): bit-exactness against the host, SysTick's
//! instructions per tick, and the production build's flash, stack and
//! instructions per step.

use super::qemu::VariantRun;
use super::{PRODUCTION, VARIANTS};
use controller::Method;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// `controller/firmware/budgets.toml`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Budgets {
    /// Budgets of the production build: the controller in f32 on the Cortex-M4F.
    pub m4f_f32: BudgetM4f,
    /// Largest |u_MCU − u_host| (N) accepted in any build; 0 means bit-exact
    /// (every output, `u`, `ẑ2` and status, has the host's bits).
    pub max_abs_diff_vs_host_n: f64,
}

/// Budgets of `fw-f32` on the Cortex-M4F.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BudgetM4f {
    /// Flash of the firmware proper (recording excluded), bytes.
    pub flash_bytes: u64,
    /// Stack high-water mark, bytes.
    pub stack_bytes: u64,
    /// Max instructions of one controller step, per method id: every method
    /// of the table needs one (a method without one is a violation).
    pub instructions_per_step_max: BTreeMap<String, f64>,
}

/// Reads the budget file.
pub fn load_budgets(fw: &Path) -> Result<Budgets, String> {
    let p = fw.join("budgets.toml");
    let text = std::fs::read_to_string(&p).map_err(|e| format!("cannot read {}: {e}", p.display()))?;
    let b: Budgets = toml::from_str(&text).map_err(|e| format!("{}: {e}", p.display()))?;
    for k in b.m4f_f32.instructions_per_step_max.keys() {
        if Method::from_id(k).is_none() {
            return Err(format!("{}: m4f_f32.instructions_per_step_max: unknown method `{k}`", p.display()));
        }
    }
    Ok(b)
}

/// Every budget and host-comparison violation of a run (empty: all good).
pub fn violations(budgets: &Budgets, variants: &BTreeMap<&'static str, VariantRun>) -> Vec<String> {
    let mut out = Vec::new();
    let tol = budgets.max_abs_diff_vs_host_n;
    for v in VARIANTS {
        let r = &variants[v.key];
        if (r.insns_per_tick - 40.0).abs() > 1e-9 {
            out.push(format!("{}: SysTick counted {} instructions per tick, expected 40 under -icount shift=0 on mps2", v.label, r.insns_per_tick));
        }
        for (id, m) in &r.methods {
            let ok = if tol == 0.0 { m.bit_exact() } else { m.max_abs_diff_u <= tol && m.status_mismatches == 0 };
            if !ok {
                out.push(format!(
                    "{} {id}: commands differ from the host's f{} controller: max |Δu| = {:e} N (tolerance {tol:e}), {} outputs and {} status words differ",
                    v.label,
                    if v.bin == "fw-f32" { 32 } else { 64 },
                    m.max_abs_diff_u,
                    m.mismatches,
                    m.status_mismatches
                ));
            }
        }
    }
    let prod = &variants[PRODUCTION];
    let b = &budgets.m4f_f32;
    if prod.sizes.flash > b.flash_bytes {
        out.push(format!("flash {} B > budget {} B (fw-f32, Cortex-M4F)", prod.sizes.flash, b.flash_bytes));
    }
    for (id, m) in &prod.methods {
        if m.stack_bytes > b.stack_bytes {
            out.push(format!("{id}: stack {} B > budget {} B (fw-f32, Cortex-M4F)", m.stack_bytes, b.stack_bytes));
        }
        match b.instructions_per_step_max.get(id) {
            Some(&lim) if m.insns_max > lim => out.push(format!("{id}: {} instructions in the longest f32 step > budget {lim} (Cortex-M4F)", m.insns_max)),
            Some(_) => {}
            // A method of the table that ran without a budget is not checked, so it does not pass.
            None => out.push(format!("{id}: no instruction budget (budgets.toml has no m4f_f32.instructions_per_step_max.{id})")),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mcu::{MethodRun, Sizes};

    /// Every variant ran every method of the table, well within `budgets(…, 1000.0)`.
    fn runs() -> BTreeMap<&'static str, VariantRun> {
        let run = MethodRun { steps: 10, insns_mean: 100.0, insns_max: 200.0, insns_min: 50.0, stack_bytes: 1000, hash_equal: true, ..Default::default() };
        VARIANTS
            .iter()
            .map(|v| {
                let methods = Method::ALL.iter().map(|m| (m.id().to_string(), run.clone())).collect();
                let sizes = Sizes { flash: 1000, ram: 100, replay: 0 };
                (
                    v.key,
                    VariantRun { sizes, insns_per_tick: 40.0, cyccnt_calib: 0, controller_bytes: 500, methods, wall_s: 0.1, machine: v.target.qemu_machine },
                )
            })
            .collect()
    }

    fn budgets(ids: &[&str], insns: f64) -> Budgets {
        let instructions_per_step_max = ids.iter().map(|k| (k.to_string(), insns)).collect();
        Budgets { m4f_f32: BudgetM4f { flash_bytes: 4096, stack_bytes: 4096, instructions_per_step_max }, max_abs_diff_vs_host_n: 0.0 }
    }

    #[test]
    fn a_method_without_an_instruction_budget_is_a_violation() {
        let all: Vec<&str> = Method::ALL.iter().map(|m| m.id()).collect();
        assert_eq!(violations(&budgets(&all, 1000.0), &runs()), Vec::<String>::new());
        // li2019 ran but budgets.toml gives it no budget: a failed check, not a pass.
        let v = violations(&budgets(&["fteso-ftc-pam", "fteso-ftc"], 1000.0), &runs());
        assert_eq!(v.len(), 1, "{v:?}");
        assert!(v[0].starts_with("li2019: no instruction budget"), "{v:?}");
        // Over budget is one too, per method.
        assert_eq!(violations(&budgets(&all, 150.0), &runs()).len(), Method::ALL.len());
    }
}
