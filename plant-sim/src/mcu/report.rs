//! **Report**: the `--json` object and the human-readable table of a
//! `plant-sim mcu` run.

use super::qemu::VariantRun;
use super::{variants, McuReport, Precision, Variant, PRODUCTION, TARGETS};
use controller::Method;
use serde_json::{json, Map, Value};
use std::fmt::Write as _;

fn variant_json(v: &Variant, r: &VariantRun, id: &str) -> Value {
    let m = &r.methods[id];
    json!({
        "target": v.target.key,
        "precision": v.precision.id(),
        "board": v.target.board.name,
        "instructions_per_step_mean": m.insns_mean,
        "instructions_per_step_max": m.insns_max,
        "instructions_per_step_min": m.insns_min,
        "stack_bytes": m.stack_bytes,
        "stack_config_bytes": m.config_stack_bytes,
        "stack_loop_bytes": m.loop_stack_bytes,
        "step_stack_bytes": m.step_stack_bytes,
        "flash_bytes": r.sizes.flash,
        "ram_bytes": r.sizes.ram,
        "steps": m.steps,
        "max_abs_diff_vs_host_n": m.max_abs_diff_u,
        "max_abs_diff_vs_host_z2hat": m.max_abs_diff_z2,
        "bit_exact_vs_host": m.bit_exact(),
        "qemu_machine": r.machine,
        "dwt_cyccnt_sum": m.cyccnt_sum,
    })
}

/// The `--json` object: one key per method; the top-level fields are the
/// production build (controller in f32 on the Cortex-M4F), the other builds
/// are nested under their [`Variant::key`] (`f64_m4f`, `f32_m7`, `f64_m7`:
/// every row of `TARGETS` in both precisions).
pub fn to_json(r: &McuReport) -> Value {
    let mut top = Map::new();
    let vs = variants();
    let prod = &r.variants[PRODUCTION];
    for m in Method::ALL {
        let id = m.id();
        let Value::Object(mut o) = variant_json(&vs[0], prod, id) else { unreachable!() };
        for v in vs.iter().filter(|v| v.key() != PRODUCTION) {
            o.insert(v.key(), variant_json(v, &r.variants[&v.key()], id));
        }
        o.insert("replay_bytes".into(), json!(prod.sizes.replay));
        o.insert("controller_struct_bytes".into(), json!(prod.controller_bytes));
        o.insert("instructions_per_systick_tick".into(), json!(prod.insns_per_tick));
        o.insert("dwt_cyccnt_modelled".into(), json!(prod.cyccnt_calib != 0));
        o.insert("budget_ok".into(), json!(r.violations.is_empty()));
        top.insert(id.into(), Value::Object(o));
    }
    Value::Object(top)
}

/// `1234567.4` → `1,234,567`.
pub fn thousands(x: f64) -> String {
    let n = x.round() as i64;
    let s = n.abs().to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    if n < 0 {
        format!("-{out}")
    } else {
        out
    }
}

/// The human-readable table.
pub fn to_table(r: &McuReport) -> String {
    let prod = &r.variants[PRODUCTION];
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Controller step on a microcontroller: Case 1, first {} control samples ({:.1} s) of each method's f64 closed loop, replayed in firmware.",
        r.steps,
        r.steps as f64 * 0.01
    );
    let _ = writeln!(s, "{} with -icount shift=0: SysTick counted {} instructions per tick (measured).", r.qemu_version, prod.insns_per_tick);
    if prod.cyccnt_calib == 0 {
        let _ = writeln!(s, "DWT CYCCNT read 0: QEMU does not model it, so costs are instruction counts (IPC = 1), not cycles.");
    } else {
        let _ = writeln!(s, "DWT CYCCNT counted {} cycles over the 200,000-instruction calibration loop.", prod.cyccnt_calib);
    }
    let _ = writeln!(s);
    let _ = writeln!(s, "| method | build | instructions/step mean | max | stack (B) | of which step (B) | flash (B) | static RAM (B) | max abs diff u vs host (N) | bit-exact |");
    let _ = writeln!(s, "|---|---|---:|---:|---:|---:|---:|---:|---:|---|");
    let vs = variants();
    for m in Method::ALL {
        for v in &vs {
            let vr = &r.variants[&v.key()];
            let x = &vr.methods[m.id()];
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                m.id(),
                v.label(),
                thousands(x.insns_mean),
                thousands(x.insns_max),
                thousands(x.stack_bytes as f64),
                thousands(x.step_stack_bytes as f64),
                thousands(vr.sizes.flash as f64),
                thousands(vr.sizes.ram as f64),
                x.max_abs_diff_u,
                if x.bit_exact() { "yes" } else { "no" }
            );
        }
    }
    let _ = writeln!(s);
    let id = Method::PROPOSED.id();
    let ratios: Vec<String> = TARGETS
        .iter()
        .map(|t| {
            let [a, b] = Precision::ALL.map(|precision| r.variants[&Variant { target: t, precision }.key()].methods[id].insns_mean);
            format!("{} ({}) {:.2}×", t.name, t.notes[1], b / a)
        })
        .collect();
    let _ = writeln!(s, "f64/f32 cost ({id}, mean): {}.", ratios.join(", "));
    let _ = writeln!(
        s,
        "Flash is the firmware proper (.vector_table+.text+.rodata+.data); the embedded recording ({} B, section .replay) sits in its own region.\nStatic RAM (.data+.bss) is mostly the controller state (Controller<f32>: {} B), kept in a static as a firmware would.",
        prod.sizes.replay, prod.controller_bytes
    );
    let pm = &prod.methods[id];
    let _ = writeln!(
        s,
        "Stack: high-water mark from the reset stack pointer (stack painting), the larger of decoding+validating the config frame and building the controller ({} B, {id}, f32 M4F) and the control loop ({} B); the step itself uses the column \"of which step\" below the loop's frame.",
        pm.config_stack_bytes, pm.loop_stack_bytes
    );
    let _ = writeln!(s, "QEMU wall time: {}.", vs.iter().map(|v| format!("{} {:.2} s", v.key(), r.variants[&v.key()].wall_s)).collect::<Vec<_>>().join(", "));
    if r.violations.is_empty() {
        let _ = writeln!(s, "Budgets (controller/firmware/budgets.toml) and host comparison: all met.");
    } else {
        let _ = writeln!(s, "VIOLATIONS:");
        for v in &r.violations {
            let _ = writeln!(s, "  - {v}");
        }
    }
    s
}
