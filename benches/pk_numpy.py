#!/usr/bin/env python3
"""The 30-mode p-k benchmark of issue 28: a Nastran-like OP4 model, fluttersim's p-k against a
classical p-k in NumPy on the same data.

    python3 benches/pk_numpy.py build WORK [--blocks 15]   # write WORK/{struct,qhh}.op4, pkN.json, pk.npz
    python3 benches/pk_numpy.py pk WORK                    # the NumPy p-k alone (what is timed)
    python3 benches/pk_numpy.py check WORK BIN_DIR         # fluttersim's p-k = NumPy's, root by root

`benches/pk_numpy.sh` builds, checks and times both as whole commands. CI runs `build` and
`check` on a small case (`--blocks 3`, 6 modes, about 3 s: .ci/run).

The model
---------
The doublet-lattice plate of tests/data/dlm_plate.json (DLR's PanelAero, Mach 0.5; a bending and
a torsion mode; 15 k from 0.001 to 2, as an MKAERO1 card lists them) taken `--blocks` times, the
stiffness of block b scaled by 1.2**b (so the wind-off frequencies of its two modes by 1.2**(b/2):
with 15 blocks, 30 modes from 49 to 370 rad/s, bending and torsion branches interleaved), then
seen in other coordinates: q = T x with T = I + 0.05 R (R seeded Gaussian / sqrt(n)), so

    MHH = T^T M T,  KHH = T^T K T,  QHH(k) = T^T Q(k) T      (all full, M and K positive definite)

A congruence changes no eigenvalue: every p-k root of the 30-mode model is a root of one block,
so besides the NumPy p-k there is a second, exact reference: the flutter point of the first
block, which is the plate itself (`flutter --model tests/data/dlm_plate.json --method pk` with
linear interpolation), and `check` compares with it too. Each block's flutter speed grows with
its stiffness (by 1.2**(b/2)), so the first block flutters first (about 149.8 m/s).

pyNastran writes MHH and KHH to struct.op4 and QHH as one complex record per k (one MKAERO1
card, Mach 0.5), as a SOL 145 DMAP loop writes it; the model file points at them with linear
interpolation in k (Nastran's default), the density 1.225 kg/m^3, the semichord 0.5 m and 20
speeds, 100 to 195 m/s. The same matrices go to pk.npz for the NumPy script (it reads them in
milliseconds; fluttersim parses the OP4 text files, so the comparison does not favour us).

The NumPy p-k (the classical iteration, as a user would write it)
------------------------------------------------------------------
For each speed, for each mode: start from the mode's roots at the previous two speeds
extrapolated linearly (as fluttersim does), then repeat:
k = Im p b / U, Q(k) linearly interpolated between the knots (a knot Q(0) = Re Q(k1) added below
the table, extrapolated from the last two knots above it, as fluttersim does), a full
`numpy.linalg.eig` of the 2n x 2n first-order matrix
[[0, I], [-M^-1 (K - q Q(k)), -M^-1 C]], the eigenvalue nearest the previous estimate, until p
moves by less than 1e-12 |p| (k converged to round-off). A mode whose Re p changes sign between
two speeds is refined by the Illinois variant of regula falsi on Re p(U), each evaluation a
converged root, to 1e-12 of the speed. The sweep starts where fluttersim's does: from the
wind-off frequencies at the speed where the lowest mode has k = 20, followed in 40 geometric
steps to the first speed (started at 100 m/s from the wind-off frequencies, the nearest
eigenvalue puts two of these closely spaced modes on one root), and a step on which two modes
meet on one root is redone in 2, 4, ... sub-steps, as fluttersim does.
"""
import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PLATE = ROOT / "tests" / "data" / "dlm_plate.json"
STIFFNESS_RATIO = 1.2      # block b has K scaled by STIFFNESS_RATIO**b
MIXING = 0.05              # T = I + MIXING * R / sqrt(n)
SEED = 28
SPEEDS = np.arange(100.0, 195.0 + 1e-9, 5.0)   # 20 speeds
MACH = 0.5

# The NumPy p-k's convergence: p moves by less than this, relative (k to round-off).
P_RTOL = 1e-12
MAX_ITERATIONS = 500
# The crossing: regula falsi to this fraction of the speed.
CROSSING_RTOL = 1e-12
# The continuation from wind-off and the halving of a step on which two modes meet (fluttersim's
# LADDER_K, LADDER_STEPS, PK_MAX_HALVINGS and its merged-root test).
LADDER_K = 20.0
LADDER_STEPS = 40
MAX_HALVINGS = 8
MERGED_TOL = 1e-8


def plate():
    d = json.loads(PLATE.read_text())
    t = d["aero"]["table"]
    ks = np.array(t["k"], dtype=float)
    qs = np.array(t["real"], dtype=float) + 1j * np.array(t["imag"], dtype=float)
    return (np.array(d["modal"]["mass"], dtype=float), np.array(d["modal"]["stiffness"], dtype=float),
            ks, qs, d["aero"]["semichord"], d["air"]["density"])


def model_matrices(blocks):
    m0, k0, ks, q0, b, rho = plate()
    n = 2 * blocks
    m, k = np.zeros((n, n)), np.zeros((n, n))
    q = np.zeros((len(ks), n, n), dtype=complex)
    for i in range(blocks):
        s = slice(2 * i, 2 * i + 2)
        m[s, s] = m0
        k[s, s] = STIFFNESS_RATIO**i * k0
        q[:, s, s] = q0
    rng = np.random.default_rng(SEED)
    t = np.eye(n) + MIXING * rng.standard_normal((n, n)) / np.sqrt(n)
    mm, kk = t.T @ m @ t, t.T @ k @ t
    qq = np.einsum("ji,kjl,lm->kim", t, q, t)
    mm, kk = 0.5 * (mm + mm.T), 0.5 * (kk + kk.T)
    assert np.linalg.eigvalsh(mm).min() > 0 and np.linalg.eigvalsh(kk).min() > 0
    return mm, kk, ks, qq, b, rho


def build(work, blocks):
    from pyNastran.op2.result_objects.matrix import Matrix
    from pyNastran.op4.op4 import OP4

    work.mkdir(parents=True, exist_ok=True)
    m, k, ks, q, b, rho = model_matrices(blocks)
    n = m.shape[0]
    op4 = OP4()
    op4.write_op4(str(work / "struct.op4"), {"MHH": Matrix("MHH", 6, m), "KHH": Matrix("KHH", 6, k)},
                  name_order=["MHH", "KHH"], precision="double", is_binary=False)
    # One QHH record per k, as a DMAP loop writes them (pyNastran keys matrices by name: one
    # file per record, then joined).
    parts = []
    for i, qk in enumerate(q):
        p = work / f"_qhh_{i}.op4"
        op4.write_op4(str(p), {"QHH": Matrix("QHH", 1, qk)}, precision="double", is_binary=False)
        parts.append(p.read_text())
        p.unlink()
    (work / "qhh.op4").write_text("".join(parts))
    model = {
        "name": f"pk{n}",
        "description": f"benches/pk_numpy.py: {blocks} doublet-lattice plates (tests/data/dlm_plate.json), "
                       f"stiffness x {STIFFNESS_RATIO}^b, in mixed coordinates (T = I + {MIXING} R)",
        "modal": {
            "names": [f"{kind}{i}" for i in range(blocks) for kind in ("bending", "torsion")],
            "mass": {"op4": "struct.op4", "matrix": "MHH"},
            "stiffness": {"op4": "struct.op4", "matrix": "KHH"},
        },
        "aero": {
            "semichord": b,
            "interpolation": "linear",
            "op4": {"file": "qhh.op4", "matrix": "QHH",
                    "mkaero": [{"mach": [MACH], "k": [float(x) for x in ks]}], "mach": MACH},
        },
        "air": {"density": rho},
        "speeds": {"start": float(SPEEDS[0]), "stop": float(SPEEDS[-1]), "step": 5.0},
    }
    (work / f"pk{n}.json").write_text(json.dumps(model, indent=1) + "\n")
    np.savez(work / "pk.npz", M=m, K=k, k=ks, Q=q, b=b, rho=rho, speeds=SPEEDS)
    w = np.sqrt(np.sort(np.linalg.eigvals(np.linalg.solve(m, k)).real))
    print(f"wrote {work}/pk{n}.json: {n} modes, wind-off {w[0]:.2f} to {w[-1]:.2f} rad/s, "
          f"{len(ks)} k, cond(M) {np.linalg.cond(m):.1f}", file=sys.stderr)
    return work / f"pk{n}.json"


class Pk:
    """The classical p-k: per mode, a full eig of the 2n x 2n first-order matrix per iteration."""

    def __init__(self, m, k, ks, qs, b, rho):
        self.n = m.shape[0]
        self.minv = np.linalg.inv(m)
        self.k, self.b, self.rho = k, b, rho
        self.ks = np.concatenate([[0.0], ks])
        self.qs = np.concatenate([[qs[0].real.astype(complex)], qs])
        self.iterations = 0

    def q(self, k):
        i = min(np.searchsorted(self.ks, k, side="right") - 1, len(self.ks) - 2)
        t = (k - self.ks[i]) / (self.ks[i + 1] - self.ks[i])
        return (1 - t) * self.qs[i] + t * self.qs[i + 1]

    def eig(self, u, k):
        n = self.n
        a = np.zeros((2 * n, 2 * n), dtype=complex)
        a[:n, n:] = np.eye(n)
        a[n:, :n] = -self.minv @ (self.k - 0.5 * self.rho * u * u * self.q(k))
        self.iterations += 1
        return np.linalg.eig(a)[0]

    def root(self, u, p):
        for _ in range(MAX_ITERATIONS):
            ev = self.eig(u, abs(p.imag) * self.b / u)
            new = ev[np.argmin(np.abs(ev - p))]
            if abs(new - p) <= P_RTOL * abs(new):
                return new
            p = new
        raise RuntimeError(f"p-k did not converge at U = {u} from p = {p}")

    def crossing(self, u0, u1, p0, p1):
        """Illinois regula falsi on Re p(U) between two speeds of opposite damping."""
        f0, f1 = p0.real, p1.real
        side = 0
        p = p0
        while u1 - u0 > CROSSING_RTOL * u1:
            u = (u0 * f1 - u1 * f0) / (f1 - f0)
            p = self.root(u, p0 + (p1 - p0) * (u - u0) / (u1 - u0))
            if (p.real < 0) == (f0 < 0):
                u0, f0, p0 = u, p.real, p
                if side == -1:
                    f1 *= 0.5
                side = -1
            else:
                u1, f1, p1 = u, p.real, p
                if side == 1:
                    f0 *= 0.5
                side = 1
            if f0 == f1:
                break
        return u, p

    def row(self, u, guesses):
        return [self.root(u, p) for p in guesses]

    def merged(self, row):
        """Two modes on one root (fluttersim's test: within 1e-8 of the highest frequency)."""
        return any(abs(a - b) <= MERGED_TOL * self.omega_max
                   for i, a in enumerate(row) for b in row[i + 1:])

    def advance(self, history, u):
        """The roots at u from the rows before it, `history` = [(speed, row), ...] (the last
        one or two): each guess extrapolated linearly in speed from the last two rows, as
        fluttersim does, which keeps approaching branches apart; halved sub-steps while two
        modes meet on one root."""
        def guesses(hist, u):
            (ua, a), (ub, b) = (hist[-2], hist[-1]) if len(hist) > 1 else (hist[-1], hist[-1])
            t = (u - ub) / (ub - ua) if ub > ua else 0.0
            return [y + (y - x) * t for x, y in zip(a, b)]

        row = self.row(u, guesses(history, u))
        halvings = 0
        while self.merged(row):
            halvings += 1
            if halvings > MAX_HALVINGS:
                raise RuntimeError(f"two modes on one root at U = {u}")
            n = 1 << halvings
            hist = list(history[-2:])
            u0 = hist[-1][0]
            for m in range(1, n + 1):
                um = u0 + (u - u0) * m / n
                row = self.row(um, guesses(hist, um))
                hist = [hist[-1], (um, row)]
        return row

    def sweep(self, speeds):
        w0 = np.sqrt(np.sort(np.linalg.eigvals(self.minv @ self.k).real))
        self.omega_max = w0[-1]
        # From near wind-off (the lowest mode at k = 20) up to the first speed in 40 geometric
        # steps, as fluttersim does: started at 100 m/s from the wind-off frequencies, the
        # nearest eigenvalue puts two modes on one root.
        low = self.b * w0[0] / LADDER_K
        ladder = [low * (speeds[0] / low) ** (i / LADDER_STEPS) for i in range(LADDER_STEPS)]
        history = [(ladder[0], self.row(ladder[0], [1j * w for w in w0]))]
        for u in ladder[1:] + [speeds[0]]:
            history = [history[-1], (u, self.advance(history, u))]
        rows, flutter = [history[-1][1]], []
        for u0, u in zip(speeds, speeds[1:]):
            roots = self.advance(history, u)
            history = [history[-1], (u, roots)]
            for j, (a, b) in enumerate(zip(rows[-1], roots)):
                if (a.real < 0) != (b.real < 0):
                    uf, pf = self.crossing(u0, u, a, b)
                    flutter.append((uf, pf, j))
            rows.append(roots)
        return rows, flutter


def load(work):
    z = np.load(Path(work) / "pk.npz")
    return Pk(z["M"], z["K"], z["k"], z["Q"], float(z["b"]), float(z["rho"])), z["speeds"]


def g_of(p):
    return 2.0 * p.real / p.imag


def run_pk(work):
    t0 = time.perf_counter()
    pk, speeds = load(work)
    rows, flutter = pk.sweep(speeds)
    dt = time.perf_counter() - t0
    for uf, pf, j in flutter:
        print(f"NumPy p-k: mode {j} crosses at U = {uf:.10f}, omega = {pf.imag:.8f} rad/s "
              f"({pf.imag / 2 / np.pi:.8f} Hz), k = {pf.imag * pk.b / uf:.8f}")
    print(f"NumPy p-k: {len(speeds)} speeds x {pk.n} modes, {pk.iterations} full eig of "
          f"{2 * pk.n} x {2 * pk.n}, {dt:.2f} s")
    return pk, speeds, rows, flutter


# fluttersim's p-k roots against the NumPy p-k's, relative |dp|/|p| over all roots of all speeds:
# both converge p to round-off in k (NumPy to P_RTOL, fluttersim to its own k tolerance), and the
# 2n x 2n eig against fluttersim's n x n route differs by round-off of the conditioning.
# Measured 2026-12-24: 1.0e-13 (30 modes), 8.6e-14 (6 modes).
ROOT_RTOL = 1e-12
# Nastran's g = 2 Re p / Im p at every root: absolute, since g passes through zero; measured
# 2.0e-13 (30 modes), 1.6e-13 (6 modes).
G_ATOL = 2e-12
# The first crossing, each refined to 1e-12 of the speed, speed and frequency: measured 9.0e-15
# (30 modes), 7.4e-15 (6 modes).
FLUTTER_RTOL = 1e-13
# Every crossing against the plate's own flutter point, scaled: the congruence T^T (.) T in
# floating point and the plate's separate sweep; measured 2.2e-13 (30 modes), 3.6e-13 (6).
BLOCK_RTOL = 4e-12


def check(work, bin_dir):
    import subprocess

    work = Path(work)
    model = next(work.glob("pk*.json"))
    out = subprocess.run([str(Path(bin_dir) / "flutter"), "--model", str(model), "--method", "pk",
                          "--json", "--quiet"], capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"flutter failed:\n{out.stderr}")
    ours = json.loads(out.stdout)
    pk, speeds, rows, flutter = run_pk(work)
    worst_p = worst_g = 0.0
    assert len(ours["sweep"]) == len(speeds)
    for row, u, theirs in zip(ours["sweep"], speeds, rows):
        assert abs(row["speed"] - u) <= 1e-12 * u, (row["speed"], u)
        mine = [complex(m["re"], m["im"]) for m in row["modes"]]
        assert len(mine) == len(theirs), (len(mine), len(theirs))
        for p in theirs:
            q = min(mine, key=lambda z: abs(z - p))
            worst_p = max(worst_p, abs(q - p) / abs(p))
            worst_g = max(worst_g, abs(g_of(q) - g_of(p)))
    print(f"every root within {worst_p:.1e} of NumPy's (tolerance {ROOT_RTOL:.0e}), Nastran's g "
          f"within {worst_g:.1e} (tolerance {G_ATOL:.0e})")
    assert worst_p <= ROOT_RTOL and worst_g <= G_ATOL
    onsets = [f for f in ours["flutter"] if f.get("onset") is not False]
    assert flutter, "the NumPy p-k found no crossing"
    uf, pf, _ = flutter[0]
    f = ours["flutter"][0]
    du = abs(f["speed"] - uf) / uf
    dw = abs(f["frequency"] - pf.imag) / pf.imag
    print(f"flutter: fluttersim U = {f['speed']:.10f}, omega = {f['frequency']:.8f}; NumPy U = "
          f"{uf:.10f}, omega = {pf.imag:.8f}: {du:.1e}, {dw:.1e} (tolerance {FLUTTER_RTOL:.0e})")
    assert du <= FLUTTER_RTOL and dw <= FLUTTER_RTOL, onsets
    check_blocks(work, bin_dir, onsets)
    return ours, f


def check_blocks(work, bin_dir, onsets):
    """The exact reference: every crossing of the mixed model is block b's, the plate's flutter
    point scaled by STIFFNESS_RATIO**(b/2) in speed and frequency (the same k)."""
    import subprocess

    plate_model = json.loads(PLATE.read_text())
    plate_model["aero"]["interpolation"] = "linear"
    path = Path(work) / "plate_linear.json"
    path.write_text(json.dumps(plate_model))
    out = subprocess.run([str(Path(bin_dir) / "flutter"), "--model", str(path), "--method", "pk",
                          "--speeds", "100:195:5", "--json", "--quiet"],
                         capture_output=True, text=True, check=True)
    f0 = json.loads(out.stdout)["flutter"][0]
    worst = 0.0
    for f in onsets:
        b = round(2.0 * np.log(f["speed"] / f0["speed"]) / np.log(STIFFNESS_RATIO))
        s = STIFFNESS_RATIO ** (b / 2.0)
        worst = max(worst, abs(f["speed"] / (s * f0["speed"]) - 1),
                    abs(f["frequency"] / (s * f0["frequency"]) - 1))
    print(f"{len(onsets)} crossings = the plate's ({f0['speed']:.10f} m/s, {f0['frequency']:.8f} "
          f"rad/s) scaled by {STIFFNESS_RATIO}^(b/2): within {worst:.1e} (tolerance "
          f"{BLOCK_RTOL:.0e})")
    assert worst <= BLOCK_RTOL


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("build")
    b.add_argument("work", type=Path)
    b.add_argument("--blocks", type=int, default=15)
    p = sub.add_parser("pk")
    p.add_argument("work", type=Path)
    c = sub.add_parser("check")
    c.add_argument("work", type=Path)
    c.add_argument("bin_dir", type=Path)
    a = ap.parse_args()
    if a.cmd == "build":
        build(a.work, a.blocks)
    elif a.cmd == "pk":
        run_pk(a.work)
    else:
        check(a.work, a.bin_dir)
    return 0


if __name__ == "__main__":
    sys.exit(main())
