#!/usr/bin/env python3
"""Writes tests/data/op4/pynastran_*.op4 with pyNastran's OP4 writer (pip package pyNastran):
third-party files that tests/op4.rs reads back exactly. Run from the repository root; the
files are committed (a few kB), so the Rust tests need no Python.

Values: real[i][j] = (i + 1)/(j + 3) - 0.1 j, complex[i][j] = real[i][j] + 1j (0.5 i - j/7),
with [0][1] = 1e-300 and [2][0] = -2.5e+300 in the real matrix (IEEE arithmetic gives the same
doubles in Rust); the sparse matrix has 1.5 at (0, 2), 2.0 at (1, 0), 3.0 at (2, 2).
"""
import numpy as np
import scipy.sparse as sp
from pyNastran.op2.result_objects.matrix import Matrix
from pyNastran.op4.op4 import OP4


def real(n, m):
    a = np.array([[(i + 1) / (j + 3) - 0.1 * j for j in range(m)] for i in range(n)])
    a[0][1] = 1e-300
    a[2][0] = -2.5e300
    return a


def cplx(n, m):
    return np.array([[(i + 1) / (j + 3) - 0.1 * j + 1j * (0.5 * i - j / 7) for j in range(m)]
                     for i in range(n)])


op4 = OP4()
op4.write_op4("tests/data/op4/pynastran_dense.op4",
              {"KHH": Matrix("KHH", 6, real(4, 4)), "QHH": Matrix("QHH", 2, cplx(3, 2))},
              name_order=["KHH", "QHH"], precision="double", is_binary=False)
op4.write_op4("tests/data/op4/pynastran_single.op4", {"QHH": Matrix("QHH", 2, cplx(3, 2))},
              precision="single", is_binary=False)
s = sp.coo_matrix(np.array([[0, 0, 1.5], [2.0, 0, 0], [0, 0, 3.0]]))
op4.write_op4("tests/data/op4/pynastran_sparse.op4", {"SPA": Matrix("SPA", 2, s)},
              precision="double", is_binary=False)
