#!/usr/bin/env python3
"""`flutter --f06` read by pyNastran's F06 flutter reader, the crossing it shows against ours.

Usage: check_f06.py BIN_DIR WORK_DIR

For each model, pyNastran's `make_flutter_response` reads the FLUTTER SUMMARY tables; the speed
where a mode's Nastran damping g = 2 Re p/Im p crosses zero upwards (linear interpolation
between the tabulated speeds, as one reads a V-g plot) and the frequency (Hz) there must be
fluttersim's flutter point (refined by bisection to 1e-12). The difference is the interpolation
between sweep points.
"""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from pyNastran.f06.parse_flutter import make_flutter_response

# (model, the units pyNastran is told, a sweep around the flutter speed, fine enough that the
# linear interpolation of g(V) between its points is a small error).
MODELS = [
    ("wind_tunnel_wing", "si", "20:30:0.1"),
    ("dimitriadis_dn", "si", "20:30:0.1"),
    ("goland", "si", "120:150:0.1"),
]
# Linear interpolation of g(V) over one sweep step (and the F06's 8 digits) against the refined
# crossing; measured 2.8e-7 (speed) and 1.4e-5 (frequency) at worst over the three models.
SPEED_RTOL = 3e-6
FREQUENCY_RTOL = 1.5e-4


def main(bin_dir, work):
    work = Path(work)
    work.mkdir(parents=True, exist_ok=True)
    for name, units, speeds in MODELS:
        f06 = work / f"{name}.f06"
        out = subprocess.run(
            [str(Path(bin_dir) / "flutter"), "--model", f"models/{name}.json", "--speeds", speeds,
             "--f06", str(f06), "--json", "--quiet"], capture_output=True, text=True, check=True)
        ours = [p for p in json.loads(out.stdout)["flutter"] if p.get("onset", True)]
        response = make_flutter_response(str(f06), f06_units=units, out_units=units)[1]
        res = response.results  # modes × speeds × [kfreq, 1/kfreq, V, g, f, Re, Im]
        found = []
        for m in range(res.shape[0]):
            v, g, f = res[m, :, 2], res[m, :, 3], res[m, :, 4]
            for i in range(len(v) - 1):
                if g[i] < 0 <= g[i + 1]:
                    t = -g[i] / (g[i + 1] - g[i])
                    found.append((v[i] + t * (v[i + 1] - v[i]), f[i] + t * (f[i + 1] - f[i])))
        assert len(found) >= len(ours) > 0, (name, found, ours)
        for p in ours:
            speed, hz = min(found, key=lambda c: abs(c[0] - p["speed"]))
            dv = abs(speed - p["speed"]) / p["speed"]
            df = abs(hz - p["frequency"] / (2 * np.pi)) / (p["frequency"] / (2 * np.pi))
            print(f"{name}: pyNastran's V-g crossing {speed:.5f} at {hz:.5f} Hz, ours "
                  f"{p['speed']:.5f}: speed {dv:.1e} (tolerance {SPEED_RTOL:.0e}), frequency "
                  f"{df:.1e} (tolerance {FREQUENCY_RTOL:.0e})")
            assert dv <= SPEED_RTOL and df <= FREQUENCY_RTOL, name


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(*sys.argv[1:])
