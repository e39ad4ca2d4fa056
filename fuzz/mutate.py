#!/usr/bin/env python3
"""Mutation fuzzer for plant-sim's scenario and vehicle files (issue 12).

Mutates sim/scenarios/case1..3.toml and sim/vehicles/odin.toml,
runs `plant-sim sim --scenario FILE --json` on each mutant with a timeout and
classifies the outcome:

  panic     exit code 101 (a Rust panic)
  abort     killed by a signal (e.g. SIGABRT on a failed allocation)
  hang      still running after the timeout (default 20 s)
  nonfinite accepted (exit 0) but a metric in the JSON is null, NaN, ±inf
            or |x| >= 1e300 (a max over nothing), or the JSON is missing
  accepted  exit 0, every metric finite
  diverged  exit 7: the run stopped because the plant state diverged
  rejected  any other exit code (the scenario was refused with a message)

Every mutant is a pure function of (--seed, index), so a run is reproducible.
Findings (panic, abort, hang, nonfinite) are written to --keep DIR with the
stderr of the run, to become regression tests.

    python3 fuzz/mutate.py --count 2000 --seed 1 --jobs 2
    python3 fuzz/mutate.py --count 50 --timeout 20        # a quick smoke run
"""

import argparse
import json
import math
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCEN_DIR = os.path.join(ROOT, "plant-sim", "scenarios")
VEH = os.path.join(ROOT, "plant-sim", "vehicles", "odin.toml")
BASES = ["case1.toml", "case2.toml", "case3.toml"]

NUMBERS = [
    "0", "0.0", "-0.0", "-1", "-1.0", "1", "1.0", "0.5", "2", "3", "8", "9", "1e-300", "1e300", "1e9", "1e20", "1e5", "1e6", "1e7",
    "9223372036854775807", "-9223372036854775808", "nan", "-nan", "inf", "-inf", "1.5707963267948966", "-1.5707963267948966", "3.14159",
    "1e-9", "0.001", "0.01", "0.1", "0.0005", "10.0", "20.0", "100.0", "0.3", "1.0000001", "200.0", "1e-5", "-1e-300", "0.25",
]
STRINGS = [
    '"spiral"', '"hold"', '"none"', '"constant"', '"gauss-markov"', '"abrupt"', '"incipient"', '"stuck"', '"force"', '"acceleration"',
    '"fteso-ftc-pam"', '"fteso-ftc"', '"li2019"', '""', '"odin"', '"/dev/zero"', '"/etc/passwd"', '"\\u001b[31mred\\u001b[0m"', '"x"',
    '"/nonexistent/v.toml"', '"."',
]
KEYS = [
    "name", "duration_s", "control_period_s", "plant_step_s", "seed", "method", "model_scale", "vehicle", "kind", "radius_m", "omega_rad_s",
    "vz_m_s", "eta", "eta_dot", "speed_m_s", "beta_deg", "alpha_deg", "thruster", "start_s", "severity", "ramp_s", "force_n", "K", "L",
    "alpha1", "beta1", "beta2", "sigma1", "sigma2", "psi", "p", "eps", "k2", "f", "k1_a", "k1_b_scale", "t1", "t2", "t3", "k1_units", "bogus",
    "g_m_s2", "mass_kg", "buoyancy_n", "inertia_kg_m2", "r_g_m", "r_b_m", "added_mass", "linear_damping", "quadratic_damping", "thrust_limit_n",
    "position_m", "direction",
]
TABLES = ["[initial]", "[reference]", "[current]", "[[fault]]", "[gains]", "[[thruster]]", "[bogus]"]
ARRAY_RE = re.compile(r"\[([^\[\]]*)\]")


def read(p):
    with open(p, "rb") as f:
        return f.read()


def rnum(rng):
    if rng.random() < 0.7:
        return rng.choice(NUMBERS)
    return repr(rng.choice([-1, 1]) * 10 ** rng.uniform(-12, 12))


def rvalue(rng):
    r = rng.random()
    if r < 0.55:
        return rnum(rng)
    if r < 0.8:
        return rng.choice(STRINGS)
    if r < 0.95:
        n = rng.choice([0, 1, 3, 5, 6, 7, 12])
        return "[" + ", ".join(rnum(rng) for _ in range(n)) + "]"
    return rng.choice(["true", "{}", "[[1.0]]", "1979-05-27", '"' + "A" * rng.choice([100, 10000, 1000000]) + '"'])


def value_lines(lines):
    return [i for i, l in enumerate(lines) if "=" in l and not l.lstrip().startswith("#")]


def set_value(line, v):
    k = line.split("=", 1)[0]
    return k + "= " + v


def mutate_text(text, rng):
    """One to three structural or byte-level mutations of TOML text (bytes in, bytes out)."""
    for _ in range(rng.choice([1, 1, 1, 2, 3])):
        lines = text.decode("utf-8", "replace").split("\n")
        vl = value_lines(lines)
        op = rng.random()
        if op < 0.30 and vl:  # replace a value
            i = rng.choice(vl)
            lines[i] = set_value(lines[i], rvalue(rng))
        elif op < 0.40 and vl:  # replace one element of an array
            i = rng.choice(vl)
            m = list(ARRAY_RE.finditer(lines[i]))
            if m:
                parts = m[0].group(1).split(",")
                j = rng.randrange(len(parts))
                parts[j] = " " + rnum(rng)
                lines[i] = lines[i][: m[0].start(1)] + ",".join(parts) + lines[i][m[0].end(1):]
            else:
                lines[i] = set_value(lines[i], rvalue(rng))
        elif op < 0.50 and lines:  # delete a line
            del lines[rng.randrange(len(lines))]
        elif op < 0.58 and lines:  # duplicate a line
            i = rng.randrange(len(lines))
            lines.insert(i, lines[i])
        elif op < 0.70:  # insert a key (often one that does not apply here)
            i = rng.randrange(len(lines) + 1)
            lines.insert(i, rng.choice(KEYS) + " = " + rvalue(rng))
        elif op < 0.75:  # insert a table header
            i = rng.randrange(len(lines) + 1)
            lines.insert(i, rng.choice(TABLES))
        elif op < 0.80:  # many copies of a fault (or thruster) table
            n = rng.choice([0, 1, 2, 10, 1000, 100000])
            hdr = rng.choice(["[[fault]]", "[[fault]]\nthruster = 3\nkind = \"incipient\"\nstart_s = 1.0", "[[thruster]]"])
            lines.append("\n".join([hdr] * n))
        elif op < 0.86:  # byte-level damage
            b = bytearray("\n".join(lines).encode())
            kind = rng.randrange(6)
            pos = rng.randrange(len(b) + 1)
            if kind == 0:
                b[pos:pos] = b"\x00"
            elif kind == 1:
                b[pos:pos] = b"\xff\xfe"
            elif kind == 2:
                b[pos:pos] = b"\x1b[2J\x1b[31m"
            elif kind == 3 and b:
                b[min(pos, len(b) - 1)] ^= 1 << rng.randrange(8)
            elif kind == 4:
                del b[pos:]
            else:
                b[pos:pos] = bytes([rng.randrange(256)])
            text = bytes(b)
            continue
        elif op < 0.92:  # timing keys: the substep / sample counts
            k = rng.choice(["duration_s", "control_period_s", "plant_step_s"])
            lines.insert(0, f"{k} = {rng.choice(['1e-300', '1e9', '1e20', '1e5', '1e6', '1e7', '1.0', '0.5', '0.25', '0.001', '0.0001', '1e-7', '2.0'])}")
            lines = dedupe_top(lines, k)
        else:  # only a few keys
            keep = [l for l in lines if rng.random() < 0.1]
            lines = keep or ["duration_s = 10.0"]
        text = "\n".join(lines).encode()
    return text


def dedupe_top(lines, key):
    """Keeps the first assignment of a top-level key (before any table)."""
    out, seen, top = [], False, True
    for l in lines:
        s = l.strip()
        if s.startswith("["):
            top = False
        if top and re.match(rf"^{re.escape(key)}\s*=", s):
            if seen:
                continue
            seen = True
        out.append(l)
    return out


def make_case(seed, idx, work):
    """Writes mutant `idx` under `work` and returns (scenario path, description)."""
    rng = random.Random(f"{seed}:{idx}")
    d = os.path.join(work, str(idx))
    os.makedirs(d, exist_ok=True)
    base = rng.choice(BASES)
    scen = read(os.path.join(SCEN_DIR, base))
    r = rng.random()
    if r < 0.60:  # mutate the scenario
        return write(d, "s.toml", mutate_text(scen, rng)), f"{base} mutated"
    if r < 0.92:  # mutate the vehicle
        vtext = mutate_text(read(VEH), rng)
        write(d, "v.toml", vtext)
        s = re.sub(rb'vehicle = "odin"', b'vehicle = "v.toml"', scen)
        if rng.random() < 0.3:
            s = mutate_text(s, rng)
        return write(d, "s.toml", s), f"{base} + odin.toml mutated"
    # special vehicle paths: device, FIFO, directory, huge file
    kind = rng.choice(["/dev/zero", "fifo", "dir", "big", "symlink"])
    if kind == "/dev/zero":
        target = "/dev/zero"
    elif kind == "fifo":
        target = os.path.join(d, "fifo.toml")
        os.mkfifo(target)
    elif kind == "dir":
        target = d
    elif kind == "big":
        target = os.path.join(d, "big.toml")
        with open(target, "wb") as f:
            f.write(read(VEH) + b"\n# " + b"x" * (3 << 20) + b"\n")
    else:
        target = os.path.join(d, "link.toml")
        os.symlink(VEH, target)
    s = scen.replace(b'vehicle = "odin"', b'vehicle = "' + target.encode() + b'"')
    return write(d, "s.toml", s), f"{base} + vehicle {kind}"


def write(d, name, data):
    p = os.path.join(d, name)
    with open(p, "wb") as f:
        f.write(data)
    return p


def nonfinite(obj):
    """Names the first non-finite metric of a sim --json object (None if all finite)."""
    for k, v in obj.items():
        if k in ("wall_time_s",):
            continue
        if isinstance(v, float) and (not math.isfinite(v) or abs(v) >= 1e300):
            return k
        if v is None:
            return k
    return None


def run_one(binary, seed, idx, work, timeout):
    path, desc = make_case(seed, idx, work)
    t0 = time.monotonic()
    p = subprocess.Popen([binary, "sim", "--scenario", path, "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        out, err = p.communicate()
        return idx, desc, "hang", None, err, time.monotonic() - t0
    rc = p.returncode
    if rc == 101:
        cls, why = "panic", None
    elif rc < 0:
        cls, why = "abort", f"signal {-rc}"
    elif rc == 0:
        try:
            obj = json.loads(out.decode().strip().splitlines()[-1])
            bad = nonfinite(obj)
        except Exception as e:  # noqa: BLE001
            obj, bad = None, f"unparsable JSON: {e}"
        cls, why = ("nonfinite", bad) if bad else ("accepted", None)
    elif rc == 7:
        cls, why = "diverged", None
    else:
        cls, why = "rejected", f"exit {rc}"
    return idx, desc, cls, why, err, time.monotonic() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--count", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--start", type=int, default=0, help="first mutant index")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=20.0)
    ap.add_argument("--bin", default=os.path.join(ROOT, "target", "release", "plant-sim"))
    ap.add_argument("--keep", default=None, help="copy findings (panic/abort/hang/nonfinite) into this directory")
    ap.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args()
    if not os.path.exists(a.bin):
        sys.exit(f"error: {a.bin} not found (cargo build --release -p plant-sim)")
    work = tempfile.mkdtemp(prefix="plant-sim-fuzz-")
    counts = {k: 0 for k in ["panic", "abort", "hang", "nonfinite", "accepted", "diverged", "rejected"]}
    findings = []
    t0 = time.monotonic()
    try:
        with ThreadPoolExecutor(max_workers=a.jobs) as ex:
            futs = [ex.submit(run_one, a.bin, a.seed, i, work, a.timeout) for i in range(a.start, a.start + a.count)]
            for n, f in enumerate(futs, 1):
                idx, desc, cls, why, err, dt = f.result()
                counts[cls] += 1
                if cls in ("panic", "abort", "hang", "nonfinite"):
                    msg = err.decode("utf-8", "replace").strip().splitlines()
                    findings.append({"index": idx, "input": desc, "class": cls, "why": why, "stderr": msg[-1][:200] if msg else ""})
                    if a.keep:
                        dst = os.path.join(a.keep, f"{cls}-{a.seed}-{idx}")
                        shutil.rmtree(dst, ignore_errors=True)
                        shutil.copytree(os.path.join(work, str(idx)), dst, symlinks=True, ignore=lambda d, names: [x for x in names if x.endswith("fifo.toml")])
                        with open(os.path.join(dst, "stderr.txt"), "wb") as fh:
                            fh.write(err[-4096:])
                    if not a.quiet:
                        print(f"  [{idx}] {cls:9} {desc}: {why or ''} {findings[-1]['stderr'][:120]}", file=sys.stderr)
                if not a.quiet and n % 100 == 0:
                    print(f"  {n}/{a.count} {counts}", file=sys.stderr)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    summary = {"seed": a.seed, "start": a.start, "count": a.count, "timeout_s": a.timeout, "wall_s": round(time.monotonic() - t0, 1), **counts}
    if a.json:
        print(json.dumps({**summary, "findings": findings}))
    else:
        print(" ".join(f"{k}={v}" for k, v in summary.items()))
    bad = counts["panic"] + counts["abort"] + counts["hang"] + counts["nonfinite"]
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
