"""Closed loops checked by python-control (a third-party implementation), issue 30.

fluttersim exports the open-loop plant of models/conner_flap_ase.json (the aeroelastic state
space with the flap actuator in series, `plant_*` arrays); python-control closes the loop with
the controller of models/controllers/conner_flap_suppression.json and must find

1. at the closed-loop flutter speed fluttersim reports, a pair of closed-loop poles on the
   imaginary axis at the reported frequency, stable just below and unstable just above;
2. the gain and phase margins fluttersim reports at 20 m/s (`ct.stability_margins` of the loop
   broken at the flap command);
3. with the controller's gain zero, the open-loop poles;
4. for `simulate --command flap=step:...` at 20 m/s, open and closed loop, the logged response
   (h, theta, beta, the flap position) equal to `ct.forced_response` of the exported plant (with
   the loop closed by `ct.feedback`) under the same step, and the settled values the report
   gives equal to `ct.dcgain`;
5. with a rate- and position-limited actuator (closed loop, a step that saturates both), the
   logged response equal to SciPy's `solve_ivp` of the same closed loop with the same
   saturation (the rate clipped, a hard stop), and the same limits reported as reached.

Usage: check_control.py BIN_DIR OUT_DIR
"""

import json
import subprocess
import sys
from pathlib import Path

import control as ct
import numpy as np

MODEL = "models/conner_flap_ase.json"
CONTROLLER = "models/controllers/conner_flap_suppression.json"

# fluttersim bisects the speed to 1e-12; the closed-loop poles of python-control (its own
# feedback algebra and LAPACK eigenvalues) at that speed have |Re λ| at round-off of |λ|
# times the speed error's sensitivity. Measured: |Re λ|/|λ| = 3e-13.
NEUTRAL_RTOL = 3e-12
# The crossing frequency (fluttersim's at the bisected speed): measured 1e-10 relative (the
# JSON's digits).
FREQUENCY_RTOL = 1e-9
# Margins: fluttersim bisects each crossover to 1e-12 in ω; python-control interpolates on its
# own grid and refines. Measured: 2e-12 (gain and its frequency), 5e-12 (phase).
MARGIN_RTOL = 1e-10
# A step command: both sides exact for a step (fluttersim's first-order hold, python-control's
# matrix exponential with linear interpolation of the input between samples), so only
# round-off over 3000 steps. Measured: 3.7e-14 (open), 4.9e-14 (closed) of each output's peak.
STEP_RTOL = 5e-13
# The static gain: fluttersim's d - C A^-1 b against ct.dcgain (its own solve). Measured: 2.5e-15
# (open), 1.3e-15 (closed).
DC_RTOL = 3e-14


def run(bin_dir, *args):
    out = subprocess.run([str(Path(bin_dir) / args[0]), *args[1:]], check=True,
                         capture_output=True, text=True)
    return out.stdout


def plant_at(bin_dir, out_dir, speed):
    path = Path(out_dir) / f"plant_{speed:.6f}.npz"
    run(bin_dir, "export", "--model", MODEL, "--speed", repr(speed), "--format", "npz",
        "--out", str(path))
    z = np.load(path)
    names = lambda key: [str(s) for s in z[key]]
    return (ct.ss(z["plant_A"], z["plant_B"], z["plant_C"], z["plant_D"]),
            names("plant_input_names"), names("plant_output_names"))


def closed_loop(plant, inputs, outputs, controller, gain=1.0):
    """u_command += K y_sensors (positive feedback), the plant's other inputs open."""
    sensors = [outputs.index(s) for s in controller["inputs"]]
    commands = [inputs.index(c) for c in controller["outputs"]]
    K = gain * np.array(controller["gain"], dtype=float)
    # python-control: feedback(sys1, sys2, sign=+1) closes u1 = r + sys2 y1.
    loop = ct.feedback(plant[sensors, commands], ct.ss([], [], [], K), sign=+1)
    return loop


def full_loop(plant, inputs, outputs, controller):
    """The plant with every input and output, u_command += K y_sensors (positive feedback)."""
    K = np.zeros((len(inputs), len(outputs)))
    gain = np.array(controller["gain"], dtype=float)
    for r, c in enumerate(controller["outputs"]):
        for q, y in enumerate(controller["inputs"]):
            K[inputs.index(c), outputs.index(y)] = gain[r, q]
    return ct.feedback(plant, ct.ss([], [], [], K), sign=+1)


def read_log(log, topics_fields):
    from mcap.reader import make_reader
    series = {f: [] for _, f in topics_fields}
    with open(log, "rb") as f:
        for _, ch, m in make_reader(f).iter_messages(topics=[t for t, _ in topics_fields]):
            msg = json.loads(m.data)
            for t, field in topics_fields:
                if ch.topic == t:
                    series[field].append(msg[field])
    return {k: np.array(v) for k, v in series.items()}


def check_step_command(bin_dir, out_dir, controller):
    """simulate --command flap=step against python-control, open and closed loop."""
    amplitude, duration = 0.01, 3.0
    p, i, o = plant_at(bin_dir, out_dir, 20.0)
    command = i.index("flap_command")
    for label, extra, system in [
        ("open", [], p),
        ("closed", ["--controller", CONTROLLER], full_loop(p, i, o, controller)),
    ]:
        log = Path(out_dir) / f"command_step_{label}.mcap"
        report = json.loads(run(bin_dir, "simulate", "--model", MODEL, "--speed", "20",
                                "--command", f"flap=step:amplitude={amplitude}",
                                "--duration", repr(duration), "--dt", "0.001",
                                "--out", str(log), "--json", *extra))
        fields = [("/section/state", "h"), ("/section/state", "theta"),
                  ("/section/state", "beta"), ("/section/control", "flap_position"),
                  ("/section/control", "flap_command")]
        ours = read_log(log, fields)
        n = len(ours["h"])
        T = np.arange(n) * 1e-3
        resp = ct.forced_response(system[:, command], T, np.full(n, amplitude))
        dc = ct.dcgain(system[:, command])
        gains = {g["name"]: g["static_gain"] for g in report["command"]["outputs"]}
        worst, dc_worst = 0.0, 0.0
        for _, name in fields[:4]:
            theirs = resp.outputs[o.index(name)]
            err = np.max(np.abs(ours[name] - theirs)) / np.max(np.abs(theirs))
            worst = max(worst, err)
            assert err < STEP_RTOL, (label, name, err)
            g = float(np.ravel(dc)[o.index(name)])
            dc_worst = max(dc_worst, abs(gains[name] - g) / abs(g))
            assert abs(gains[name] - g) <= DC_RTOL * abs(g), (label, name, gains[name], g)
        assert np.all(ours["flap_command"] == amplitude)
        print(f"simulate --command flap=step ({label} loop): python-control's forced_response "
              f"within {worst:.1e} of the peak, static gains within {dc_worst:.1e} of ct.dcgain")


# Saturation: SciPy's DOP853 at rtol 1e-12 with max_step 1e-4 s (its error estimate does not
# see the kinks of a clipped rate; the short step bounds what it misses) against fluttersim's
# Dopri5 with every switch located. Measured: 1.4e-9 of each output's peak.
LIMITED_RTOL = 2e-8


def check_limited_actuator(bin_dir, out_dir, controller):
    """A saturating closed-loop step against solve_ivp with the same rate limit and stop."""
    from scipy.integrate import solve_ivp
    rate, stop, amplitude, duration = 1.0, 0.015, np.radians(1.0), 0.5
    model = json.loads(Path(MODEL).read_text())
    model["section"]["flap"]["actuator"].update({"max_rate": rate, "max_position": stop})
    limited = Path(out_dir) / "conner_flap_ase_limited.json"
    limited.write_text(json.dumps(model))
    log = Path(out_dir) / "command_limited.mcap"
    report = json.loads(run(bin_dir, "simulate", "--model", str(limited), "--speed", "20",
                            "--controller", CONTROLLER, "--command", "flap=step:amplitude=1deg",
                            "--duration", repr(duration), "--dt", "0.001", "--out", str(log),
                            "--json"))
    hit = {l["limit"]: l for l in report["limits"]}
    assert hit["max_rate"]["hit"] and hit["max_position"]["hit"], report["limits"]
    p, i, o = plant_at(bin_dir, out_dir, 20.0)
    z = np.load(Path(out_dir) / "plant_20.000000.npz")
    act = [str(s) for s in z["plant_state_names"]].index("flap_actuator_0")
    loop = full_loop(p, i, o, controller)
    A, b = np.asarray(loop.A), np.asarray(loop.B)[:, i.index("flap_command")]
    C = np.asarray(loop.C)

    def rhs(t, x):
        dx = A @ x + b * amplitude
        d = np.clip(dx[act], -rate, rate)
        if abs(x[act]) >= stop and d * x[act] > 0:
            d = 0.0
        dx[act] = d
        return dx

    T = np.arange(int(round(duration / 1e-3)) + 1) * 1e-3
    sol = solve_ivp(rhs, (0, duration), np.zeros(A.shape[0]), method="DOP853", t_eval=T,
                    rtol=1e-12, atol=1e-15, max_step=1e-4)
    x = sol.y
    x[act] = np.clip(x[act], -stop, stop)
    theirs = C @ x
    fields = [("/section/state", "h"), ("/section/state", "theta"),
              ("/section/state", "beta"), ("/section/control", "flap_position")]
    ours = read_log(log, fields)
    worst = 0.0
    for _, name in fields:
        y = theirs[o.index(name)]
        err = np.max(np.abs(ours[name] - y)) / np.max(np.abs(y))
        worst = max(worst, err)
        assert err < LIMITED_RTOL, (name, err)
    print(f"limited actuator (closed loop, rate {rate} rad/s, stop {stop} rad): solve_ivp within "
          f"{worst:.1e} of the peak; rate limit first at t = {hit['max_rate']['first_s']} s, "
          f"stop at t = {hit['max_position']['first_s']} s")


def main(bin_dir, out_dir):
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    controller = json.loads(Path(CONTROLLER).read_text())
    report = json.loads(run(bin_dir, "flutter", "--model", MODEL, "--controller", CONTROLLER,
                            "--margins-at", "20", "--json", "--quiet"))
    control = report["control"]
    onset = [c for c in control["closed_loop"]["changes"] if c["onset"]][0]
    u_f, w_f = onset["speed"], onset["frequency"]
    print(f"fluttersim closed-loop flutter: U = {u_f:.10f}, omega = {w_f:.8f} rad/s")

    plant, inputs, outputs = plant_at(bin_dir, out_dir, u_f)
    poles = ct.poles(closed_loop(plant, inputs, outputs, controller))
    crit = poles[np.argmax(poles.real)]
    print(f"python-control at that speed: critical pole {crit}")
    assert abs(crit.real) / abs(crit) < NEUTRAL_RTOL, crit
    assert abs(abs(crit.imag) - w_f) / w_f < FREQUENCY_RTOL, (crit, w_f)
    for factor, stable in [(0.999, True), (1.001, False)]:
        p, i, o = plant_at(bin_dir, out_dir, u_f * factor)
        top = ct.poles(closed_loop(p, i, o, controller)).real.max()
        assert (top < 0) == stable, (factor, top)

    # With zero gain the closed loop is the open loop (poles of the plant with its actuator).
    p0 = np.sort_complex(ct.poles(closed_loop(plant, inputs, outputs, controller, gain=0.0)))
    open_poles = np.sort_complex(ct.poles(plant))
    assert np.allclose(p0, open_poles, rtol=1e-10, atol=1e-10)
    open_onset = [c for c in control["open_loop"]["changes"] if c["onset"]][0]
    p, i, o = plant_at(bin_dir, out_dir, open_onset["speed"])
    top = ct.poles(p)
    crit = top[np.argmax(top.real)]
    assert abs(crit.real) / abs(crit) < NEUTRAL_RTOL, crit

    # Margins at 20 m/s: the loop broken at the flap command, L = -K G (positive feedback).
    p, i, o = plant_at(bin_dir, out_dir, 20.0)
    sensors = [o.index(s) for s in controller["inputs"]]
    command = i.index(controller["outputs"][0])
    K = np.array(controller["gain"], dtype=float)
    L = -(ct.ss([], [], [], K) * p[sensors, command])
    gm, pm, sm, wpc, wgc, wms = ct.stability_margins(L, returnall=True)
    ours = control["margins"]
    print("python-control gain margins", list(zip(wpc, gm)), "phase", list(zip(wgc, pm)))
    print("fluttersim     gain margins", ours["gain"], "phase", ours["phase"])
    for w, g in ours["gain"]:
        j = np.argmin(abs(np.asarray(wpc) - w))
        assert abs(wpc[j] - w) <= MARGIN_RTOL * max(w, 1.0) and abs(gm[j] - g) / g < MARGIN_RTOL, (w, g)
    for w, ph in ours["phase"]:
        j = np.argmin(abs(np.asarray(wgc) - w))
        theirs = (pm[j] + 180.0) % 360.0 - 180.0
        assert abs(wgc[j] - w) / w < MARGIN_RTOL and abs(theirs - ph) < MARGIN_RTOL * 180, (w, ph)
    assert len(ours["gain"]) == len(gm) and len(ours["phase"]) == len(pm)
    # simulate --controller at 26 m/s (between the open- and closed-loop flutter speeds): the
    # closed-loop response decays at python-control's least-damped closed-loop root, and the
    # log carries the actuator position.
    log = Path(out_dir) / "closed_26.mcap"
    sim = json.loads(run(bin_dir, "simulate", "--model", MODEL, "--speed", "26", "--controller",
                         CONTROLLER, "--out", str(log), "--json"))
    p, i, o = plant_at(bin_dir, out_dir, 26.0)
    cl = ct.poles(closed_loop(p, i, o, controller))
    osc = cl[abs(cl.imag) > 1e-9 * abs(cl)]
    top = osc[np.argmax(osc.real)]
    print(f"simulate --controller at 26 m/s: predicted {sim['predicted_growth_rate']}, measured "
          f"{sim['measured_growth_rate']}; python-control {top.real}")
    assert top.real < 0 and abs(sim["predicted_growth_rate"] - top.real) < 1e-9 * abs(top)
    assert abs(sim["measured_growth_rate"] - top.real) < 1e-6 * abs(top.real)
    from mcap.reader import make_reader
    with open(log, "rb") as f:
        reader = make_reader(f)
        positions = [json.loads(m.data)["flap_position"]
                     for _, ch, m in reader.iter_messages(topics=["/section/control"])]
    assert len(positions) > 1000 and max(abs(x) for x in positions) > 0, len(positions)
    check_step_command(bin_dir, out_dir, controller)
    check_limited_actuator(bin_dir, out_dir, controller)
    print("closed loop, margins, zero-gain loop, closed-loop and commanded responses agree with "
          "python-control")


# Control columns of a modal table (issue 30, item 1): models/conner_flap_table_ase.json is the
# same flap section as 2 modes + a flap control column and hinge row (modal.controls). Its
# closed-loop flutter speed equals the section's to the difference of the two fits (measured
# 4.2e-4 in tests/control_columns.rs); 10x.
TABLE_MODEL = "models/conner_flap_table_ase.json"
TABLE_CONTROLLER = "models/controllers/conner_flap_table_suppression.json"
TABLE_VS_SECTION_RTOL = 5e-3


def check_control_columns(bin_dir, out_dir):
    """python-control on the exported plant of the table model: a neutral closed-loop pole at
    the closed-loop flutter speed fluttersim reports, stable below and unstable above; the speed
    is the section's."""
    out = Path(out_dir) / "columns"
    out.mkdir(parents=True, exist_ok=True)
    controller = json.loads(Path(TABLE_CONTROLLER).read_text())

    def onset(model, ctrl):
        report = json.loads(run(bin_dir, "flutter", "--model", model, "--controller", ctrl,
                                "--json", "--quiet"))
        return [c for c in report["control"]["closed_loop"]["changes"] if c["onset"]][0]

    def plant(speed):
        path = out / f"plant_{speed:.6f}.npz"
        run(bin_dir, "export", "--model", TABLE_MODEL, "--speed", repr(speed), "--format",
            "npz", "--out", str(path))
        z = np.load(path)
        names = lambda key: [str(s) for s in z[key]]
        return (ct.ss(z["plant_A"], z["plant_B"], z["plant_C"], z["plant_D"]),
                names("plant_input_names"), names("plant_output_names"))

    table = onset(TABLE_MODEL, TABLE_CONTROLLER)
    section = onset(MODEL, CONTROLLER)
    u_f, w_f = table["speed"], table["frequency"]
    print(f"table model closed-loop flutter: U = {u_f:.10f} (section {section['speed']:.10f})")
    assert abs(u_f / section["speed"] - 1) < TABLE_VS_SECTION_RTOL, (u_f, section["speed"])
    p, i, o = plant(u_f)
    assert "flap_command" in i and "flap_position" in o, (i, o)
    poles = ct.poles(closed_loop(p, i, o, controller))
    crit = poles[np.argmax(poles.real)]
    print(f"python-control at that speed: critical pole {crit}")
    assert abs(crit.real) / abs(crit) < NEUTRAL_RTOL, crit
    assert abs(abs(crit.imag) - w_f) / w_f < FREQUENCY_RTOL, (crit, w_f)
    for factor, stable in [(0.999, True), (1.001, False)]:
        p, i, o = plant(u_f * factor)
        top = ct.poles(closed_loop(p, i, o, controller)).real.max()
        assert (top < 0) == stable, (factor, top)
    print("control columns: the table model's closed loop agrees with python-control")


# Sensor filters (issue 30): the suppression controller with first-order low-passes on its two
# sensors, declared in the controller file ("filters"). python-control builds the same filters
# with ct.tf and closes the loop on our exported plant (which has no filter: they are the
# controller's). Tolerances: as NEUTRAL_RTOL, FREQUENCY_RTOL and MARGIN_RTOL above; the zero-gain
# spectrum (open loop plus the filter poles, both sides LAPACK) to FILTER_POLES_RTOL, measured
# 1e-14 of the spectral radius in tests/control_filters.rs.
FILTERS = {"theta": {"time_constant": 0.004}, "h_dot": {"corner_hz": 30.0}}
FILTER_POLES_RTOL = 1e-12


def check_sensor_filters(bin_dir, out_dir):
    """A filtered controller: fluttersim's closed-loop flutter point and margins against
    python-control's ct.feedback of the exported plant with K * diag(1/(tau s + 1))."""
    out = Path(out_dir) / "filters"
    out.mkdir(parents=True, exist_ok=True)
    controller = json.loads(Path(CONTROLLER).read_text())
    controller["filters"] = FILTERS
    path = out / "filtered_controller.json"
    path.write_text(json.dumps(controller))
    taus = [FILTERS[s].get("time_constant", None) or 1.0 / (2 * np.pi * FILTERS[s]["corner_hz"])
            for s in controller["inputs"]]
    # Each SISO filter realized by python-control (tf -> ss; MIMO tf conversion needs Slycot).
    F = ct.append(*[ct.ss(ct.tf([1.0], [tau, 1.0])) for tau in taus])

    def loop(plant, inputs, outputs, gain=1.0):
        sensors = [outputs.index(s) for s in controller["inputs"]]
        commands = [inputs.index(c) for c in controller["outputs"]]
        K = ct.ss([], [], [], gain * np.array(controller["gain"], dtype=float))
        KF = K * F
        return ct.feedback(plant[sensors, commands], KF, sign=+1), KF, sensors, commands

    report = json.loads(run(bin_dir, "flutter", "--model", MODEL, "--controller", str(path),
                            "--margins-at", "20", "--json", "--quiet"))
    control = report["control"]
    onset = [c for c in control["closed_loop"]["changes"] if c["onset"]][0]
    u_f, w_f = onset["speed"], onset["frequency"]
    print(f"filtered controller: closed-loop flutter U = {u_f:.10f}, omega = {w_f:.8f} rad/s")
    p, i, o = plant_at(bin_dir, out_dir, u_f)
    poles = ct.poles(loop(p, i, o)[0])
    crit = poles[np.argmax(poles.real)]
    print(f"python-control at that speed: critical pole {crit}")
    assert abs(crit.real) / abs(crit) < NEUTRAL_RTOL, crit
    assert abs(abs(crit.imag) - w_f) / w_f < FREQUENCY_RTOL, (crit, w_f)
    for factor, stable in [(0.999, True), (1.001, False)]:
        pf, i_f, o_f = plant_at(bin_dir, out_dir, u_f * factor)
        top = ct.poles(loop(pf, i_f, o_f)[0]).real.max()
        assert (top < 0) == stable, (factor, top)
    # Zero gain: the open loop's poles plus the filter poles -1/tau.
    p0 = np.sort_complex(ct.poles(loop(p, i, o, gain=0.0)[0]))
    expected = np.sort_complex(np.concatenate([ct.poles(p), [-1.0 / t for t in taus]]))
    scale = abs(expected).max()
    assert np.allclose(p0, expected, rtol=0, atol=FILTER_POLES_RTOL * scale), (p0, expected)
    # Margins at 20 m/s of the loop broken at the flap command, the filters in it.
    p, i, o = plant_at(bin_dir, out_dir, 20.0)
    _, KF, sensors, commands = loop(p, i, o)
    L = -(KF * p[sensors, commands[0]])
    gm, pm, sm, wpc, wgc, wms = ct.stability_margins(L, returnall=True)
    ours = control["margins"]
    print("python-control gain margins", list(zip(wpc, gm)), "phase", list(zip(wgc, pm)))
    print("fluttersim     gain margins", ours["gain"], "phase", ours["phase"])
    for w, g in ours["gain"]:
        j = np.argmin(abs(np.asarray(wpc) - w))
        assert abs(wpc[j] - w) <= MARGIN_RTOL * max(w, 1.0) and abs(gm[j] - g) / g < MARGIN_RTOL, (w, g)
    for w, ph in ours["phase"]:
        j = np.argmin(abs(np.asarray(wgc) - w))
        theirs = (pm[j] + 180.0) % 360.0 - 180.0
        assert abs(wgc[j] - w) / w < MARGIN_RTOL and abs(theirs - ph) < MARGIN_RTOL * 180, (w, ph)
    assert len(ours["gain"]) == len(gm) and len(ours["phase"]) == len(pm)
    print("sensor filters: the filtered closed loop, its zero-gain spectrum and its margins agree "
          "with python-control")


# Transfer-function actuators (issue 30): the flap actuator of conner_flap_ase replaced by a
# third-order TF (DC gain 2, as given). In the exported plant, flap_command -> flap_position is
# the actuator alone (its position does not depend on the structure), so python-control's
# ct.tf of the same coefficients must give its frequency response, and its poles (ct.poles,
# and the eigenvalues of ct.tf2ss's realization) must be among the plant's. Tolerances: the
# response, two evaluations of the same rational function, measured 1.8e-16; the poles,
# eigenvalues of different realizations (LAPACK on the whole plant), measured 3.2e-15 of |p|.
TF_NUM, TF_DEN = [3.0, 2.0e4], [1.0e-2, 3.0, 1.5e3, 1.0e4]
TF_RESPONSE_RTOL = 2e-15
TF_POLE_RTOL = 3e-14


def check_transfer_actuator(bin_dir, out_dir):
    out = Path(out_dir) / "transfer"
    out.mkdir(parents=True, exist_ok=True)
    model = json.loads(Path(MODEL).read_text())
    model["section"]["flap"]["actuator"] = {"numerator": TF_NUM, "denominator": TF_DEN}
    path = out / "tf_actuator.json"
    path.write_text(json.dumps(model))
    npz = out / "plant.npz"
    run(bin_dir, "export", "--model", str(path), "--speed", "20", "--format", "npz",
        "--out", str(npz))
    z = np.load(npz)
    plant = ct.ss(z["plant_A"], z["plant_B"], z["plant_C"], z["plant_D"])
    inputs = [str(s) for s in z["plant_input_names"]]
    outputs = [str(s) for s in z["plant_output_names"]]
    g = plant[outputs.index("flap_position"), inputs.index("flap_command")]
    tf = ct.tf(TF_NUM, TF_DEN)
    worst = 0.0
    for w in [0.0, 1.0, 10.0, 70.0, 400.0, 3000.0]:
        ours, theirs = complex(g(1j * w)), complex(tf(1j * w))
        worst = max(worst, abs(ours - theirs) / abs(theirs))
    print(f"TF actuator: exported response vs ct.tf, worst {worst:.2e}")
    assert worst < TF_RESPONSE_RTOL, worst
    plant_poles = ct.poles(plant)
    for p in list(ct.poles(tf)) + list(np.linalg.eigvals(ct.tf2ss(tf).A)):
        d = abs(plant_poles - p).min()
        assert d < TF_POLE_RTOL * abs(p), (p, d)
    print("TF actuator: the exported plant has the transfer function's response and poles")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
    check_sensor_filters(sys.argv[1], sys.argv[2])
    check_transfer_actuator(sys.argv[1], sys.argv[2])
    check_control_columns(sys.argv[1], sys.argv[2])
