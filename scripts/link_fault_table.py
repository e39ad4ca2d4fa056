#!/usr/bin/env python3
"""The README's link-fault table: how each injected link fault (kind x rate)
changes Case 1 in real time.

Runs `plant-sim hil --mode realtime --scenario case1 --json` once per row
(the fault given as `--link-fault KEY=VALUE` items, seed 7) and prints a
markdown table: faults applied (the JSON's `link_faults`), deadline misses,
time under the failsafe, mean distance error (all samples and after 20 s),
SSCS, and how the run ended.

    cargo build --release
    python3 scripts/link_fault_table.py [--duration-s 30] [--transport udp] [--bin target/release/plant-sim]

Each row takes `duration_s` of wall time (real time): 15 rows x 30 s ~ 8 min.
"""
import argparse
import json
import subprocess
import sys
import time

ROWS = [
    [],
    ["drop_command_rate=0.05"],
    ["drop_command_rate=0.2"],
    ["drop_state_rate=0.2"],
    ["delay_command_ms=3"],
    ["delay_command_ms=8", "delay_command_rate=0.1"],
    ["delay_command_ms=2", "delay_command_jitter_ms=6"],
    ["duplicate_command_rate=0.2"],
    ["reorder_command_rate=0.2"],
    ["reorder_state_rate=0.2"],
    ["freeze_state_window_s=[10,11]"],
    ["freeze_state_rate=0.2"],
    ["corrupt_state_rate=0.01"],
    ["corrupt_command_rate=0.01"],
    ["corrupt_command_rate=0.001", 'corrupt_command_mode="nan"'],
]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin", default="target/release/plant-sim")
    ap.add_argument("--duration-s", default="30")
    ap.add_argument("--transport", default="udp")
    ap.add_argument("--seed", default="7", help="the injector's seed ([link] seed)")
    a = ap.parse_args()
    t0 = time.time()
    print(f"Case 1, `hil --mode realtime --transport {a.transport}`, {a.duration_s} s per row, `[link]` seed {a.seed}:\n")
    print("| `--link-fault` | faults applied | deadline misses | failsafe (s) | mean distance error (m) | after 20 s (m) | SSCS (N²) | exit |")
    print("|---|---|---|---|---|---|---|---|")
    for row in ROWS:
        cmd = [a.bin, "hil", "--scenario", "case1", "--duration-s", a.duration_s, "--mode", "realtime", "--transport", a.transport, "--json"]
        for item in [f"seed={a.seed}"] + row:
            cmd += ["--link-fault", item]
        p = subprocess.run(cmd, capture_output=True, text=True)
        try:
            j = json.loads(p.stdout)
        except json.JSONDecodeError:
            print(f"| `{' '.join(row)}` | run failed (exit {p.returncode}): {p.stderr.strip()[-200:]} ||||||", flush=True)
            continue
        applied = ", ".join(f"{k} {v}" for k, v in j["link_faults"].items() if v) or "—"
        m = j.get("metrics", j)

        def num(key, fmt):
            v = m.get(key, j.get(key))
            return format(v, fmt) if isinstance(v, (int, float)) else "—"

        end = "0" if p.returncode == 0 else f"{p.returncode}" + (" (diverged)" if j.get("diverged") else "")
        print(
            f"| `{' '.join(row) or '(none)'}` | {applied} | {j['deadline_misses']} | {j['failsafe_s']:.2f} | "
            f"{num('mean_distance_error_m', '.4f')} | {num('mean_distance_error_after_20s_m', '.4f')} | {num('sscs_n2', '.4g')} | {end} |",
            flush=True,
        )
    print(f"\n({len(ROWS)} runs in {time.time() - t0:.0f} s wall)", file=sys.stderr)


if __name__ == "__main__":
    main()
