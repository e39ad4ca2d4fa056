#!/usr/bin/env python3
"""Runs every row of tests/inputs.rs's BOUNDS table through a plant-sim binary
and classifies the outcome, to show that each rule failed on an older build:

    python3 fuzz/check_bounds.py /path/to/old/plant-sim
"""
import re, subprocess, os, sys, tempfile
BIN = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), '..', 'target', 'release', 'plant-sim')
WORK = tempfile.mkdtemp(prefix='check-bounds-')
os.chdir(os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))
src = open('tests/inputs.rs').read()
tbl = src[src.index('pub const BOUNDS'):src.index('];', src.index('pub const BOUNDS'))]
rows = re.findall(r'\(\s*"((?:[^"\\]|\\.)*)",\s*"((?:[^"\\]|\\.)*)",\s*"((?:[^"\\]|\\.)*)"\s*\)', tbl)
res = {}
for i, (what, text, key) in enumerate(rows):
    t = text.encode().decode('unicode_escape')
    p = os.path.join(WORK, f'{i}.toml')
    open(p, 'w').write(t)
    try:
        r = subprocess.run([BIN, 'sim', '--scenario', p, '--json'], capture_output=True, timeout=5)
        rc = r.returncode
        cls = 'accepted' if rc == 0 else ('panic' if rc == 101 else ('abort' if rc < 0 else 'rejected'))
        err = r.stderr.decode(errors='replace').strip().splitlines()
        named = cls == 'rejected' and f'`{key}`' in (err[-1] if err else '')
        if cls == 'rejected' and named: cls = 'rejected-same-key'
        elif cls == 'rejected': cls = 'rejected-other-key'
    except subprocess.TimeoutExpired:
        cls = 'hang>5s'
    res.setdefault(cls, []).append(what)
for k, v in res.items():
    print(k, len(v)); [print('   ', x) for x in v]
