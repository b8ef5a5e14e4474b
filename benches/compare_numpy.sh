#!/usr/bin/env bash
# Times fluttersim's 1000-speed sweep of the 50-mode Goland wing (300 states) beside numpy's
# eig loop over the same matrices, in one session on one machine. Not run by CI.
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${TMPDIR:-/tmp}/fluttersim-bench-venv"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check numpy
cargo build --release --bins
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
for u in 1 2 3; do
  ./target/release/export --model models/goland_50modes.json --speed "$u" --format npz --out "$out/u$u.npz" > /dev/null
done
echo "== numpy"
"$venv/bin/python" benches/numpy_eig.py "$out/u1.npz" "$out/u2.npz" "$out/u3.npz" 1000
echo "== fluttersim (flutter --speeds 0.2:200:0.2, tracking, crossings refined, p-k check)"
/usr/bin/time -f "%e s" ./target/release/flutter --model models/goland_50modes.json --speeds 0.2:200:0.2 --quiet > /dev/null
