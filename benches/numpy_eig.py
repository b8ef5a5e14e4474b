"""numpy's eig on the same state-space matrices as fluttersim's sweep benchmark.

A(U) of the RFA model is a quadratic in the airspeed (A = P0 + U P1 + U^2 P2: the aerodynamic
stiffness goes with U^2, damping and lag poles with U), so three exported speeds give it at any
speed. Usage: numpy_eig.py U1.npz U2.npz U3.npz [speeds]; prints ms per speed for eig (values
and vectors, what tracking needs) and eigvals.
"""
import sys
import time

import numpy as np

files = sys.argv[1:4]
count = int(sys.argv[4]) if len(sys.argv) > 4 else 1000
data = [np.load(f) for f in files]
u = np.array([float(d["speed"][0]) for d in data])
a = [d["A"] for d in data]
# Lagrange: A(U) = sum_i A_i prod_{j != i} (U - u_j)/(u_i - u_j).
def at(speed):
    out = np.zeros_like(a[0])
    for i in range(3):
        w = 1.0
        for j in range(3):
            if j != i:
                w *= (speed - u[j]) / (u[i] - u[j])
        out += w * a[i]
    return out

speeds = np.linspace(0.2, 200.0, count)
mats = [at(s) for s in speeds]
print(f"{a[0].shape[0]} states, {count} speeds, numpy {np.__version__}")
t = time.perf_counter()
for m in mats:
    np.linalg.eig(m)
eig = (time.perf_counter() - t) / count
t = time.perf_counter()
for m in mats:
    np.linalg.eigvals(m)
eigvals = (time.perf_counter() - t) / count
print(f"numpy eig (values and vectors): {1e3 * eig:.2f} ms per speed, {eig * count:.2f} s for the sweep")
print(f"numpy eigvals:                  {1e3 * eigvals:.2f} ms per speed, {eigvals * count:.2f} s for the sweep")
