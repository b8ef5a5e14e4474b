#!/usr/bin/env python3
"""`flutter --f06` read by pyNastran's F06 flutter reader, the crossing it shows against ours.

Usage: check_f06.py BIN_DIR WORK_DIR

For each model, pyNastran's `make_flutter_response` reads the FLUTTER SUMMARY tables; the speed
where a mode's Nastran damping g = 2 Re p/Im p crosses zero upwards (linear interpolation
between the tabulated speeds, as one reads a V-g plot) and the frequency (Hz) there must be
fluttersim's flutter point (refined by bisection to 1e-12). The difference is the interpolation
between sweep points.

Matched points (Nastran's PKNL layout, with DENSITY and MACH NO. columns): `flutter --mach M
--altitudes ...` writes one row per altitude; pyNastran reads it as PKNL, its density and
velocity columns are ours, its EAS (TAS·sqrt(rho/rho_SL)) and altitude (from the density, its
own standard atmosphere) are ISA's, the altitude where g crosses zero is our matched flutter
altitude, and `plot_vg_vf` draws with plot_type 'tas', 'eas' and 'alt'; the eigenvector page
of the matched flutter point carries the JSON's vector.

Flutter eigenvectors: the F06 has an "EIGENVECTOR FROM THE PK METHOD" page per crossing after
the summary tables; pyNastran reads the tables with them present (it has no reader for the
pages), and the pages, parsed here, carry the vectors of `--json` (magnitude and phase).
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


# Matched points: pyNastran's EAS is TAS·sqrt(rho/rho_SL) with its own sea-level density
# (1.22699 kg/m^3 from slug/ft^3 with R = 1716, against ISA's 1.225); rescaled to ISA's, it is
# ours to the F06's 8 digits: measured 2.4e-8.
EAS_RTOL = 3e-7
# pyNastran's altitude from the density (its own atmosphere, the same sea-level offset)
# against ISA's: measured 26.8 m over 0-6 km (17 m at sea level).
ALTITUDE_ATOL_M = 100.0
# The altitude where pyNastran's g crosses zero (linear between points 250 m apart, in its
# altitude) against our bisected matched flutter altitude: measured 19.7 m, mostly the offset.
MATCHED_ALTITUDE_ATOL_M = 100.0


def check_matched(bin_dir, work):
    import matplotlib
    matplotlib.use("Agg")
    f06 = work / "matched.f06"
    out = subprocess.run(
        [str(Path(bin_dir) / "flutter"), "--mach", "0.075", "--altitudes", "0:6000:250",
         "--f06", str(f06), "--json", "--quiet"], capture_output=True, text=True, check=True)
    ours = json.loads(out.stdout)
    response = make_flutter_response(str(f06), f06_units="si", out_units="si", make_alt=True)[1]
    assert response.method == "PKNL", response.method
    res = response.results  # modes × points × [kfreq, 1/k, rho, mach, V, g, f, re, im, eas, q, alt]
    points = ours["points"]
    assert res.shape[1] == len(points), (res.shape, len(points))
    from pyNastran.utils.atmosphere import atm_density
    rho_sl = atm_density(0., R=1716., alt_units="ft", density_units="kg/m^3")
    to_isa = (rho_sl / 1.225) ** 0.5
    worst_eas = worst_alt = 0.0
    for i, p in enumerate(points):
        assert abs(res[0, i, response.idensity] / p["density"] - 1) < 1e-7
        assert abs(res[0, i, response.ivelocity] / p["speed_forms"]["tas"] - 1) < 1e-7
        assert abs(res[0, i, response.imach] - 0.075) < 1e-9
        eas = res[0, i, response.ieas] * to_isa
        worst_eas = max(worst_eas, abs(eas / p["speed_forms"]["eas"] - 1))
        worst_alt = max(worst_alt, abs(res[0, i, response.ialt] - p["altitude"]))
    print(f"matched points: pyNastran reads {res.shape[1]} PKNL rows per mode; EAS within "
          f"{worst_eas:.1e} (tolerance {EAS_RTOL:.0e}), altitude within {worst_alt:.2e} m "
          f"(tolerance {ALTITUDE_ATOL_M} m)")
    assert worst_eas <= EAS_RTOL and worst_alt <= ALTITUDE_ATOL_M
    h = ours["matched_flutter"]["altitude"]
    names = [m["name"] for m in points[0]["modes"]]
    j = names.index(ours["matched_flutter"]["mode"])
    g, alt = res[j, :, response.idamping], res[j, :, response.ialt]
    found = [alt[i] + (alt[i + 1] - alt[i]) * (-g[i] / (g[i + 1] - g[i]))
             for i in range(len(g) - 1) if (g[i] < 0) != (g[i + 1] < 0)]
    assert found, "no sign change of g in pyNastran's table"
    err = min(abs(a - h) for a in found)
    print(f"matched points: pyNastran's g crosses zero at h = {found[0]:.1f} m, ours "
          f"{h:.1f} m: {err:.1f} m (tolerance {MATCHED_ALTITUDE_ATOL_M} m)")
    assert err <= MATCHED_ALTITUDE_ATOL_M
    for plot_type in ("tas", "eas", "alt"):
        png = work / f"matched_{plot_type}.png"
        response.plot_vg_vf(plot_type=plot_type, show=False, png_filename=str(png))
        assert png.stat().st_size > 0
    print("matched points: pyNastran's plot_vg_vf draws plot_type 'tas', 'eas' and 'alt'")
    # The matched flutter point's eigenvector page, read above by pyNastran with it present.
    check_eigenvector_pages("matched points", f06, ours["flutter_eigenvectors"])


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
        check_eigenvector_pages(name, f06, json.loads(out.stdout)["flutter_eigenvectors"])
    check_matched(bin_dir, work)


# The F06 prints magnitudes with 7 significant digits and phases with 4 decimals (degrees).
MAGNITUDE_RTOL = 1e-6
PHASE_ATOL_DEG = 1e-4


def eigenvector_pages(f06):
    """Our "EIGENVECTOR FROM THE PK METHOD" pages, parsed here (pyNastran 1.4's F06 flutter
    reader reads the FLUTTER SUMMARY tables only): per page, the velocity and the
    (magnitude, phase) of every component (scalar points, six to a line, magnitudes then
    phases)."""
    pages, lines = [], Path(f06).read_text().splitlines()
    for i, line in enumerate(lines):
        if "EIGENVECTOR FROM THE PK METHOD" not in line:
            continue
        velocity = float(lines[i + 1].split("VELOCITY =")[1])
        mags, phases, j = [], [], i + 2
        while not lines[j].lstrip().startswith("POINT ID."):
            j += 1
        j += 1
        while j + 1 < len(lines) and lines[j].startswith("0") and " S " in lines[j]:
            mags += [float(t) for t in lines[j].split()[3:]]
            phases += [float(t) for t in lines[j + 1].split()]
            j += 2
        pages.append((velocity, mags, phases))
    return pages


def check_eigenvector_pages(name, f06, vectors):
    """The eigenvector pages after the summary (which pyNastran has just read with them
    present) carry the JSON's vectors."""
    pages = eigenvector_pages(f06)
    assert len(pages) == len(vectors) > 0, (name, len(pages), len(vectors))
    worst_m = worst_p = 0.0
    for (velocity, mags, phases), e in zip(pages, vectors):
        assert abs(velocity / e["point"]["speed"] - 1) < 1e-7
        assert len(mags) == len(phases) == len(e["components"]), name
        for m, ph, c in zip(mags, phases, e["components"]):
            worst_m = max(worst_m, abs(m - c["magnitude"]) / max(c["magnitude"], 1e-300))
            d = abs(ph - c["phase_deg"])
            worst_p = max(worst_p, min(d, 360 - d) if c["magnitude"] > 0 else 0.0)
    print(f"{name}: {len(pages)} eigenvector page(s) in the F06 = the JSON's vectors: magnitude "
          f"{worst_m:.1e} (tolerance {MAGNITUDE_RTOL:.0e}), phase {worst_p:.1e} deg "
          f"(tolerance {PHASE_ATOL_DEG:.0e})")
    assert worst_m <= MAGNITUDE_RTOL and worst_p <= PHASE_ATOL_DEG, name


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(*sys.argv[1:])
