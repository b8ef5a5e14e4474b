#!/usr/bin/env bash
# Issue 28's p-k benchmark: `flutter --method pk` on a 30-mode OP4 model over 20 speeds against
# a classical NumPy p-k (a full eig of the 2n x 2n first-order matrix per mode per iteration) on
# the same matrices. Builds the model (benches/pk_numpy.py build: pyNastran writes the OP4),
# checks that both give the same roots and flutter point, then times each as a whole command,
# RUNS times (default 3), wall and CPU (user) time: on a shared machine the CPU time is the
# steadier figure. NumPy runs with OPENBLAS_NUM_THREADS=1 (for 60 x 60 matrices more threads
# only add contention). Not run by CI (.ci/run checks the 6-mode case). About 5 minutes.
set -euo pipefail
cd "$(dirname "$0")/.."
runs="${RUNS:-3}"
venv="${TMPDIR:-/tmp}/fluttersim-ci-venv"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check numpy pyNastran
cargo build --release --bin flutter
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
export OPENBLAS_NUM_THREADS=1
"$venv/bin/python" benches/pk_numpy.py build "$out"
echo "== load average: $(cut -d' ' -f1-3 /proc/loadavg), $(nproc) cores"
echo "== the same answer"
"$venv/bin/python" benches/pk_numpy.py check "$out" target/release
t="/usr/bin/time -f %e_s_wall_%U_s_user"
for i in $(seq "$runs"); do
  echo "== run $i (load average $(cut -d' ' -f1 /proc/loadavg))"
  echo -n "fluttersim: "
  $t ./target/release/flutter --model "$out/pk30.json" --method pk --quiet 2>&1 > /dev/null | grep -v '^warning' | tail -1
  echo -n "NumPy:      "
  $t "$venv/bin/python" benches/pk_numpy.py pk "$out" 2>&1 > /dev/null | tail -1
done
