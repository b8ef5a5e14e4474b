#!/usr/bin/env python3
"""Control columns in a Nastran OUTPUT4 QHH (issue 30, item 1), written by pyNastran.

models/conner_flap_table_ase.json carries Q(k) of the Conner flap section as 2 modes plus a flap
control column and its hinge-moment row (`modal.controls`). pyNastran writes the same table as
Nastran's DMAP loop writes QHH with an extra point: one complex 3x3 record per k, all named QHH,
in MKAERO order. A model file reading QHH through `aero.op4` must give the JSON model's answers
bit for bit: the open-loop flutter points and sweep, and the closed-loop flutter, gain sweep and
margins of `flutter --controller`.

Usage: check_control_columns.py BIN_DIR WORK_DIR
"""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from pyNastran.op2.result_objects.matrix import Matrix
from pyNastran.op4.op4 import OP4, read_op4

MODEL = Path("models/conner_flap_table_ase.json")
CONTROLLER = Path("models/controllers/conner_flap_table_suppression.json")
# The fields of `flutter --json` that depend on the data only (not on the file's name).
SAME = ["flutter", "divergence", "sweep", "control", "flutter_eigenvectors", "pk_check"]


def flutter(bin_dir, model):
    out = subprocess.run([str(Path(bin_dir) / "flutter"), "--model", str(model), "--controller",
                          str(CONTROLLER.resolve()), "--gains", "0:1:0.5", "--margins-at", "20",
                          "--json", "--quiet"], check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


def main(bin_dir, work):
    work = Path(work)
    work.mkdir(parents=True, exist_ok=True)
    model = json.loads(MODEL.read_text())
    table = model["aero"].pop("table")
    ks = table["k"]
    q = np.array(table["real"]) + 1j * np.array(table["imag"])
    assert q.shape == (len(ks), 3, 3), q.shape
    # pyNastran's writer keys matrices by name: one file per record, joined (check_op4.py).
    op4 = OP4()
    parts = []
    for i in range(len(ks)):
        p = work / f"_qhh_{i}.op4"
        op4.write_op4(str(p), {"QHH": Matrix("QHH", 1, q[i].astype(np.complex128))},
                      precision="double", is_binary=False)
        parts.append(p.read_text())
        p.unlink()
    (work / "qhh.op4").write_text("".join(parts))
    back = read_op4(str(work / "qhh.op4"))["QHH"].data
    assert len(back) == len(ks) and all(np.array_equal(np.asarray(r), q[i])
                                        for i, r in enumerate(back))
    model["name"] = "conner_flap_table_op4"
    model["aero"]["op4"] = {"file": "qhh.op4", "matrix": "QHH", "mach": 0.0,
                            "mkaero": [{"mach": [0.0], "k": ks}]}
    op4_model = work / "conner_flap_table_op4.json"
    op4_model.write_text(json.dumps(model))
    a, b = flutter(bin_dir, MODEL), flutter(bin_dir, op4_model)
    for key in SAME:
        assert a[key] == b[key], f"{key} differs between the JSON table and pyNastran's OP4"
    onset = [c for c in b["control"]["closed_loop"]["changes"] if c["onset"]][0]
    print(f"pyNastran's QHH ({len(ks)} records of 3x3: 2 modes + the flap column): open-loop "
          f"flutter {b['flutter'][0]['speed']:.10f}, closed loop {onset['speed']:.10f}, "
          f"the JSON table's bit for bit ({', '.join(SAME)})")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
