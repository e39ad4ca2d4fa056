#!/usr/bin/env python3
"""Independent values for the rigid-body model with the CG off the body origin.

Pure Python (no numpy), written from Fossen (2011) and his
PythonVehicleSimulator (`Hmtrx`, `m2c`), not from this repository's Rust:

    M_RB = H(r_g)^T diag(m I3, I_g) H(r_g),  H(r) = [[I3, S(r)^T], [0, I3]]
    M    = M_RB + M_A,  M_A = -diag(X_u', Y_v', Z_w', K_p', M_q', N_r')
    C_RB(nu) = [[0, -S(M11 nu1 + M12 nu2)],
                [-S(M11 nu1 + M12 nu2), -S(M21 nu1 + M22 nu2)]]   (m2c on M_RB)

Run it to regenerate tests/data/cg_offset.json (tests/model.rs reads it):

    python3 tests/data/cg_offset.py > tests/data/cg_offset.json
"""
import json

# odin.toml with r_g = (0.01, -0.005, 0.02) m (the example).
mass = 123.8
inertia = [5.46, 5.29, 5.72]  # principal, about the CG
r_g = [0.01, -0.005, 0.02]
added = [-62.5, -62.5, -62.5, -0.5, -0.5, -0.5]


def zeros(r, c):
    return [[0.0] * c for _ in range(r)]


def matmul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(len(b))) for j in range(len(b[0]))] for i in range(len(a))]


def transpose(a):
    return [list(r) for r in zip(*a)]


def smtrx(v):
    return [[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]]


def hmtrx(r):
    h = zeros(6, 6)
    for i in range(6):
        h[i][i] = 1.0
    st = transpose(smtrx(r))
    for i in range(3):
        for j in range(3):
            h[i][3 + j] = st[i][j]
    return h


def m_rb():
    mcg = zeros(6, 6)
    for i in range(3):
        mcg[i][i] = mass
        mcg[3 + i][3 + i] = inertia[i]
    h = hmtrx(r_g)
    return matmul(matmul(transpose(h), mcg), h)


def block(m, r, c):
    return [[m[r + i][c + j] for j in range(3)] for i in range(3)]


def mv(a, v):
    return [sum(a[i][k] * v[k] for k in range(3)) for i in range(3)]


def m2c(m, nu):
    m = [[0.5 * (m[i][j] + m[j][i]) for j in range(6)] for i in range(6)]
    nu1, nu2 = nu[:3], nu[3:]
    d1 = [x + y for x, y in zip(mv(block(m, 0, 0), nu1), mv(block(m, 0, 3), nu2))]
    d2 = [x + y for x, y in zip(mv(block(m, 3, 0), nu1), mv(block(m, 3, 3), nu2))]
    c = zeros(6, 6)
    s1, s2 = smtrx(d1), smtrx(d2)
    for i in range(3):
        for j in range(3):
            c[i][3 + j] = -s1[i][j]
            c[3 + i][j] = -s1[i][j]
            c[3 + i][3 + j] = -s2[i][j]
    return c


mrb = m_rb()
mfull = [[mrb[i][j] - (added[i] if i == j else 0.0) for j in range(6)] for i in range(6)]
nus = [
    [0.5, -0.2, 0.1, 0.3, -0.4, 0.2],
    [1.0, 0.0, 0.0, 0.0, 0.0, 1.0],
    [-0.3, 0.7, -0.2, 1.1, 0.05, -0.6],
    [0.0, 0.0, 0.0, 0.8, 0.8, -0.8],
]
cases = []
for nu in nus:
    c = m2c(mrb, nu)
    cases.append({"nu": nu, "c_rb": c, "c_rb_nu": [sum(c[i][k] * nu[k] for k in range(6)) for i in range(6)]})
print(json.dumps({"mass": mass, "inertia": inertia, "r_g": r_g, "added_mass": added, "m_rb": mrb, "m": mfull, "cases": cases}, indent=1))
