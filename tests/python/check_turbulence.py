"""Reads the `/gust` channel of a `simulate --input turbulence-vk|turbulence-dryden` log with
Python's mcap and checks the realized gust against the spectrum written out here from its
formula (CS-25 AMC 25.341 / MIL-HDBK-1797), with SciPy's Welch estimate:

- the variance of w equals sigma^2;
- the one-sided PSD per rad/s, averaged over bands, equals Phi_w(omega) = Phi(omega/U)/U folded
  by the sampling (the samples of a continuous process carry the aliases sum_k Phi(omega + k omega_s));

each within 4 standard errors estimated from the scatter over 20 pieces of the record.

usage: check_turbulence.py LOG.mcap
"""
import json
import sys

import numpy as np
from mcap.reader import make_reader
from scipy.signal import welch

SIGMAS = 4.0
CHUNKS = 20


def spectrum(kind, sigma, L, Omega):
    if kind == "von-karman":
        x = (1.339 * L * Omega) ** 2
        return sigma**2 * L / np.pi * (1 + 8.0 / 3.0 * x) / (1 + x) ** (11.0 / 6.0)
    x = (L * Omega) ** 2
    return sigma**2 * L / np.pi * (1 + 3 * x) / (1 + x) ** 2


def main(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        settings = next(m.metadata for m in reader.iter_metadata() if m.name == "settings")
        w = np.array(
            [json.loads(msg.data)["w"] for _, _, msg in reader.iter_messages(topics=["/gust"])]
        )
    kind = settings["spectrum"]
    sigma, L, U = float(settings["sigma"]), float(settings["scale_length"]), float(settings["speed"])
    dt = float(settings["dt_s"])
    n = len(w) // CHUNKS
    pieces = [w[i * n:(i + 1) * n] for i in range(CHUNKS)]

    # about the known mean 0: a piece's own mean would take the power below 1/T_piece out
    var = np.array([(p**2).mean() for p in pieces])
    z = (var.mean() - sigma**2) / (var.std(ddof=1) / np.sqrt(CHUNKS))
    print(f"{path}: {kind}, {len(w)} samples, variance {var.mean():.4f} (sigma^2 {sigma**2}, z = {z:.2f})")
    assert abs(z) < SIGMAS, f"variance of w: z = {z:.2f}"

    ws = 2 * np.pi / dt
    worst = 0.0
    for lo, hi in [(2, 5), (5, 15), (15, 50), (50, 150), (150, 400)]:
        est = []
        for p in pieces:
            f, P = welch(p, fs=1 / dt, window="hann", nperseg=4096, detrend="constant")
            om, P = 2 * np.pi * f, P / (2 * np.pi)
            band = (om >= lo) & (om < hi)
            est.append(P[band].mean())
        est = np.array(est)
        k = np.arange(-200, 201)[:, None]
        folded = np.abs(om[band][None, :] + k * ws)
        expected = (spectrum(kind, sigma, L, folded / U) / U).sum(axis=0).mean()
        z = (est.mean() - expected) / (est.std(ddof=1) / np.sqrt(CHUNKS))
        print(f"  PSD {lo}-{hi} rad/s: {est.mean():.4e} vs {expected:.4e} (z = {z:.2f})")
        worst = max(worst, abs(z))
    assert worst < SIGMAS, f"band PSD of w: largest z = {worst:.2f}"


if __name__ == "__main__":
    for p in sys.argv[1:]:
        main(p)
