#!/usr/bin/env python3
"""Reads the exports of `export` with NumPy and SciPy, the readers our users post-process with.

Usage: check_export.py SS.json SS.npz SS.mat

Checks, for one state space written in the three formats:
- NumPy's `load` and SciPy's `loadmat` read every matrix the JSON has, with the same shape and
  values (bit for bit: all three come from the same f64s);
- the eigenvalues NumPy computes from A (LAPACK) are the eigenvalues fluttersim exported;
- the state space rebuilt here from the structural matrices and the RFA realization (M, Cs, K,
  A0, A1, A2, D, R, E, speed, density, semichord: the equations of docs/theory.md, written
  independently) has the same eigenvalues as the exported A;
- the realization evaluated at the tabulated k reproduces the tabulated Q(k) within the fit error.
"""
import json
import sys

import numpy as np
import scipy.io

# The three files hold the same f64 values; JSON prints the shortest round-trip decimal.
SAME_VALUES_RTOL = 0.0
# Two eigen solvers (ours: nalgebra/faer; NumPy: LAPACK geev) on 12- and 40-state matrices
# relative to the largest |λ|: measured 3.6e-15 (default wing) and 6.4e-14 (Goland).
EIGENVALUE_RTOL = 1e-12
# The realization against the exported Q table, on k ≤ 1 (inside every shipped model's fit range;
# the table goes on to k = 10, where Roger's approximation is not asked to hold). Measured
# relative to the largest element at each k: 9.2e-3 on the default wing, 1.6e-2 on Goland's
# (the fits' own errors, which the binaries report); a wrong sign or scaling of any term of
# the realization gives O(1).
FIT_RANGE_K = 1.0
REALIZATION_TABLE_RTOL = 0.02


def matching_distance(a, b):
    """Largest distance between two sets of complex numbers matched greedily (sets are small)."""
    b = list(b)
    worst = 0.0
    for z in a:
        i = int(np.argmin([abs(z - w) for w in b]))
        worst = max(worst, abs(z - b[i]))
        b.pop(i)
    return worst


def rebuilt_eigenvalues(d):
    """The state space of docs/theory.md from its ingredients: M ẍ + C ẋ + K x = q Q(p b/U) x."""
    u = float(np.ravel(d["speed"])[0])
    rho = float(np.ravel(d["density"])[0])
    b = float(np.ravel(d["semichord"])[0])
    q = 0.5 * rho * u * u
    m, c, k = (np.atleast_2d(d[x]) for x in ("M", "Cs", "K"))
    n = m.shape[0]
    # the realization's rows beyond n are the recovered loads (lift, root moments): not forces.
    a0, a1, a2 = (np.atleast_2d(d[x])[:n] for x in ("rfa_A0", "rfa_A1", "rfa_A2"))
    dd = np.atleast_2d(d["rfa_D"])[:n]
    r = np.ravel(d["rfa_R"])
    e = np.atleast_2d(d["rfa_E"])
    na = r.size
    t = b / u
    m_eff = m - q * t * t * a2
    c_eff = c - q * t * a1
    k_eff = k - q * a0
    minv = np.linalg.inv(m_eff)
    # states [x, ẋ, w]: w' = (U/b) R w + E ẋ, aerodynamic force q D w.
    a = np.zeros((2 * n + na, 2 * n + na))
    a[:n, n : 2 * n] = np.eye(n)
    a[n : 2 * n, :n] = -minv @ k_eff
    a[n : 2 * n, n : 2 * n] = -minv @ c_eff
    a[n : 2 * n, 2 * n :] = q * minv @ dd
    a[2 * n :, n : 2 * n] = e
    a[2 * n :, 2 * n :] = np.diag(r) / t
    return np.linalg.eigvals(a)


def main(json_path, npz_path, mat_path):
    with open(json_path) as f:
        js = json.load(f)
    npz = np.load(npz_path)
    mat = scipy.io.loadmat(mat_path)
    numeric = [key for key, v in js.items() if not (v and isinstance(v[0], str))]
    for key in numeric:
        ref = np.array(js[key], dtype=float)
        for label, store in (("npz", npz), ("mat", mat)):
            if key not in store:
                sys.exit(f"{label}: matrix {key} missing (has {sorted(store.keys())})")
            got = np.array(store[key], dtype=float)
            # MATLAB has no vectors or 3-D conventions of its own: compare the values in order.
            if got.size != ref.size or np.max(np.abs(got.ravel() - ref.ravel()), initial=0) > SAME_VALUES_RTOL:
                sys.exit(f"{label}: {key} differs from the JSON (shape {got.shape} vs {ref.shape})")
        if npz[key].shape != ref.shape:
            sys.exit(f"npz: {key} has shape {npz[key].shape}, the JSON {ref.shape}")
    print(f"npz and mat: {len(numeric)} matrices equal to the JSON")

    a = np.array(js["A"])
    exported = np.array(js["eigenvalues_re"]) + 1j * np.array(js["eigenvalues_im"])
    scale = np.max(np.abs(exported))
    lapack = np.linalg.eigvals(a)
    err = matching_distance(lapack, exported) / scale
    print(f"eig(A) by LAPACK vs exported eigenvalues: {err:.2e} (tolerance {EIGENVALUE_RTOL:.0e})")
    if err > EIGENVALUE_RTOL:
        sys.exit("eigenvalues differ")

    rebuilt = rebuilt_eigenvalues(js)
    err = matching_distance(rebuilt, exported) / scale
    print(f"state space rebuilt from M, C, K and the RFA: {err:.2e} (tolerance {EIGENVALUE_RTOL:.0e})")
    if err > EIGENVALUE_RTOL:
        sys.exit("the exported A is not the state space of its own ingredients")

    a0, a1, a2 = (np.atleast_2d(js[x]) for x in ("rfa_A0", "rfa_A1", "rfa_A2"))
    dd, r, e = np.atleast_2d(js["rfa_D"]), np.ravel(js["rfa_R"]), np.atleast_2d(js["rfa_E"])
    q = np.array(js["Q_re"]) + 1j * np.array(js["Q_im"])
    worst = 0.0
    for i, kk in enumerate(np.ravel(js["k"])):
        if kk > FIT_RANGE_K:
            continue
        s = 1j * kk
        fit = a0 + a1 * s + a2 * s * s + dd @ np.diag(1.0 / (s - r)) @ e * s
        worst = max(worst, np.max(np.abs(fit - q[i])) / np.max(np.abs(q[i])))
    print(f"realization vs Q table: {worst:.2e} (tolerance {REALIZATION_TABLE_RTOL})")
    if worst > REALIZATION_TABLE_RTOL:
        sys.exit("the realization does not reproduce the exported Q table")


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    main(*sys.argv[1:])
