#!/usr/bin/env bash
# The timing study a real-time reviewer expects (issue 27), on this machine:
# `plant-sim jitter` with 10^6 cycles per phase at --period-us 200 (the
# OSADL farm's interval; 200 s a phase) for empty_loop, cyclictest,
# iceoryx2_event and udp, idle and under `--load cpu` (about 27 min), with
# the tuned settings where permitted (--fifo 80 --mlock when SCHED_FIFO is
# allowed). Writes OUT/summary.md, OUT/{idle,cpu}/{jitter.json,table.txt,
# jitter.png} and checks every report: its structure, and that the parsed
# cyclictest histogram agrees with cyclictest's own summary line (min and
# max equal, avg within 1 µs, overflows counted, never dropped).
#
# Usage: scripts/rt-evidence.sh [--short] [--cycles N] [--out DIR] [--bin PLANT_SIM]
#   --short   the CI form: 10^4 cycles per phase (about 20 s in all)
# Needs cyclictest (Debian rt-tests), stress-ng (Debian stress-ng), python3.
set -euo pipefail
cd "$(dirname "$0")/.."
cycles=1000000
out=out/rt-evidence
bin="${CARGO_TARGET_DIR:-target}/release/plant-sim"
while [ $# -gt 0 ]; do
  case "$1" in
    --short) cycles=10000 ;;
    --cycles) cycles="$2"; shift ;;
    --out) out="$2"; shift ;;
    --bin) bin="$2"; shift ;;
    *) echo "rt-evidence.sh: unknown argument $1 (see the header of $0)" >&2; exit 2 ;;
  esac
  shift
done
for t in cyclictest stress-ng python3; do
  command -v "$t" >/dev/null || { echo "rt-evidence.sh: $t is not on PATH (Debian packages rt-tests, stress-ng, python3)" >&2; exit 2; }
done
[ -x "$bin" ] || { echo "rt-evidence.sh: no plant-sim at $bin (cargo build --release, or --bin)" >&2; exit 2; }
tuned=()
if chrt -f 80 true 2>/dev/null; then tuned=(--fifo 80 --mlock); fi
mkdir -p "$out"
t0=$SECONDS
for load in none cpu; do
  dir="$out/$([ "$load" = none ] && echo idle || echo "$load")"
  echo "== rt-evidence: --load $load, $cycles cycles per phase, ${tuned[*]:-untuned (SCHED_FIFO not permitted)}"
  "$bin" jitter --phases empty_loop,cyclictest,iceoryx2_event,udp --period-us 200 --cycles "$cycles" \
    --load "$load" "${tuned[@]}" --out "$dir" >/dev/null
done
python3 - "$out" "$cycles" "$((SECONDS - t0))" <<'PY'
import json, sys, datetime
out, cycles, secs = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
errors = []
def check(name, v):
    def need(cond, what):
        if not cond:
            errors.append(f"{name}: {what}")
    for k in ["loop_lateness_us", "round_trip_us", "compute_us", "cycles", "settings", "machine", "load", "cyclictest"]:
        need(k in v, f"no key {k}")
    for p in ["empty_loop", "cyclictest", "iceoryx2_event", "udp"]:
        s = v["loop_lateness_us"].get(p)
        need(s is not None, f"loop_lateness_us.{p} is null")
        if s:
            for q in ["min", "p50", "p90", "p99", "p999", "p9999", "max", "count"]:
                need(q in s, f"loop_lateness_us.{p}.{q} missing")
            need(s["count"] == cycles, f"loop_lateness_us.{p}.count {s['count']} != {cycles}")
    for p in ["iceoryx2_event", "udp"]:
        need(v["round_trip_us"].get(p) is not None, f"round_trip_us.{p} is null")
    for k in ["smt", "rt_boot_flags", "plant", "controller"]:
        need(k in v["machine"], f"machine.{k} missing")
    ct = v["cyclictest"]; sm = ct.get("summary", {}); h = ct.get("histogram", [])
    lat = v["loop_lateness_us"].get("cyclictest") or {}
    n_in = sum(c for _, c in h)
    need(n_in == sm.get("total"), f"cyclictest: bins add up to {n_in}, # Total {sm.get('total')}")
    need(sm.get("total", 0) + sm.get("overflows", -1) == cycles, f"cyclictest: total + overflows != {cycles}: {sm}")
    need(lat.get("count") == cycles, f"cyclictest: count {lat.get('count')} (overflows dropped?)")
    need(lat.get("min") == sm.get("min_us"), f"cyclictest: min {lat.get('min')} != summary {sm.get('min_us')}")
    need(lat.get("max") == sm.get("max_us"), f"cyclictest: max {lat.get('max')} != summary {sm.get('max_us')}")
    if sm.get("overflows") == 0 and n_in:
        avg = sum(us * c for us, c in h) / n_in
        need(abs(avg - sm["avg_us"]) < 1.0, f"cyclictest: histogram mean {avg:.3f} vs summary avg {sm['avg_us']}")
        need(h[-1][0] == sm["max_us"], f"cyclictest: last bin {h[-1][0]} != max {sm['max_us']}")
    need(ct.get("agrees_with_summary") is True, f"cyclictest: jitter says the histogram disagrees: {ct.get('disagreement')}")
    if v["load"]["kind"] != "none":
        need((v["load"].get("cpu_s") or 0) > 0, f"load: no CPU time consumed: {v['load']}")
runs = {}
for name in ["idle", "cpu"]:
    with open(f"{out}/{name}/jitter.json") as f:
        runs[name] = json.load(f)
    check(name, runs[name])
m = runs["idle"]["machine"]
L = []
L.append(f"# Timing evidence ({'a shorter form than the study: ' if cycles < 1000000 else ''}{cycles} cycles per phase at 200 µs)\n")
L.append(f"Taken {datetime.datetime.utcnow().strftime('%Y-%m-%d %H:%M')} UTC in {secs} s on {m['kernel']} ({m['preemption']}), "
         f"{m['cpus_online']} × {m['cpu_model']}, clocksource {m['clocksource']}, SMT {m['smt'].get('active')}, "
         f"boot flags {m['rt_boot_flags'] or 'none'}; plant {m['plant']['policy']} {m['plant']['priority']}, mlock {m['plant']['mlock']}, "
         f"timer slack {m['plant']['timer_slack_ns']} ns; controller {m['controller']['policy']} {m['controller']['priority']}.\n")
for name, v in runs.items():
    ld = v["load"]
    L.append(f"## {name}: load {ld['kind']}" + (f" (`{ld['command']}`, {ld['cpu_s']} s CPU)" if ld.get("command") else "")
             + f", load average {v['machine']['load_average_start']} → {v['machine']['load_average_end']}\n")
    L.append("| µs, N = %d per phase | min | p50 | p90 | p99 | p99.9 | p99.99 | max observed (not a bound) |" % cycles)
    L.append("|---|---|---|---|---|---|---|---|")
    for what, key in [("wake-up lateness", "loop_lateness_us"), ("round trip", "round_trip_us")]:
        for p in ["empty_loop", "cyclictest", "iceoryx2_event", "udp"]:
            s = v[key].get(p)
            if s:
                L.append(f"| {what}: {p} | " + " | ".join(str(s[q]) for q in ["min", "p50", "p90", "p99", "p999", "p9999", "max"]) + " |")
    r = (v.get("cyclictest_ratio") or {}).get("empty_loop_over_cyclictest")
    if r:
        L.append(f"\nempty loop / cyclictest: {r['p50']:.2f} at p50, {r['p99']:.2f} at p99; deadline misses "
                 + ", ".join(f"{p} {v['deadline_misses'][p]}" for p in ["empty_loop", "cyclictest", "iceoryx2_event", "udp"])
                 + f". Figure: `{name}/jitter.png`.\n")
with open(f"{out}/summary.md", "w") as f:
    f.write("\n".join(L) + "\n")
print("\n".join(L))
if errors:
    print("rt-evidence: CHECK FAILED:\n  " + "\n  ".join(errors), file=sys.stderr)
    sys.exit(1)
print(f"rt-evidence: every check passed ({out}/summary.md)")
PY
