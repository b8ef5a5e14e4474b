#!/usr/bin/env bash
# The SVG plots of each kind (simulate, flutter, frf, gust) of Goland's 8-mode wing and of the
# typical section, rendered in headless Chromium (the Chromium and puppeteer-core the viewer
# check uses, ../shared/viewer) and judged by tests/plots/check_plots.js from the browser's own
# text metrics: a text outside the figure, a legend larger than its column or a label leaving
# its legend, a figure that leaves its canvas blank fail it. Then the check's own test: main's
# Goland simulate plot before issue 34 (tests/plots/fixtures/goland_simulate_main.svg, its
# texts and boxes with the curves stripped) and a hand-made plot with a legend taller than its
# column (tests/plots/fixtures/broken_legend.svg) must fail it.
#
#   tests/plots/check_plots.sh [OUTDIR]
#
# Environment: BUILD=0 to use target/release as it is; DRIVER (puppeteer-core, default the
# viewer's ${TMPDIR:-/tmp}/fluttersim-viewer-driver, installed from npm on first use);
# DOCS_IMG=docs/img to refresh the PNGs docs/plots.md shows (needs PYTHON with pillow, default
# the CI venv, to shrink them). Needs /usr/bin/chromium (Debian's package) and node/npm.
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${1:-$(mktemp -d "${TMPDIR:-/tmp}/fluttersim-plots.XXXXXX")}
DRIVER=${DRIVER:-${TMPDIR:-/tmp}/fluttersim-viewer-driver}
PYTHON=${PYTHON:-${TMPDIR:-/tmp}/fluttersim-ci-venv/bin/python}
mkdir -p "$OUT"
[ -x /usr/bin/chromium ] || { echo "no /usr/bin/chromium: apt-get install -y chromium" >&2; exit 1; }
command -v node > /dev/null || { echo "no node: apt-get install -y nodejs npm" >&2; exit 1; }
[ -d "$DRIVER/node_modules/puppeteer-core" ] \
  || { mkdir -p "$DRIVER"; (cd "$DRIVER" && npm init -y > /dev/null && npm i puppeteer-core > /dev/null); }
if [ "${BUILD:-1}" != 0 ]; then cargo build --release --bins --quiet; fi
B=target/release
P=$OUT/svg
mkdir -p "$P"
echo "== plots from the release binaries"
$B/simulate --model models/goland.json --speed 130 --input impulse:torsion1 --duration 3 \
  --out "$OUT/wing.mcap" --plot "$P/goland_simulate.svg" > /dev/null
$B/simulate --model models/goland.json --speed 130 --input impulse:torsion1 --duration 3 \
  --plot-outputs modal,lift --plot-scale log --out "$OUT/wing.mcap" --plot "$P/goland_simulate_modal.svg" > /dev/null
$B/simulate --model models/goland.json --speed 100 --input gust-1cos --duration 2 \
  --out "$OUT/wing_gust.mcap" --plot "$P/goland_simulate_gust.svg" > /dev/null
$B/flutter --model models/goland.json --quiet --plot "$P/goland_flutter.svg" > /dev/null
$B/flutter --model models/goland.json --quiet --plot-all-modes --damping g --g-limit 0.03 \
  --plot "$P/goland_flutter_all.svg" > /dev/null
$B/flutter --model models/goland_50modes.json --quiet --plot "$P/goland50_flutter.svg" > /dev/null
$B/frf --model models/goland.json --speed 120 --out "$OUT/wing_fft.mcap" --plot "$P/goland_frf.svg" > /dev/null
$B/gust --model models/goland.json --speed 100 --plot "$P/goland_gust_psd.svg" > /dev/null
$B/simulate --speed 25 --out "$OUT/section.mcap" --plot "$P/section_simulate.svg" > /dev/null
$B/flutter --quiet --plot "$P/section_flutter.svg" > /dev/null
$B/flutter --model models/ha145a_cg37.json --quiet --plot "$P/section_divergence.svg" > /dev/null
$B/frf --speed 15 --out "$OUT/section_fft.mcap" --plot "$P/section_frf.svg" > /dev/null
$B/gust --speed 15 --tuned --plot "$P/section_tuned.svg" > /dev/null
$B/lco --model models/conner_flap_freeplay.json --speeds 6:26:2 --plot "$P/section_lco.svg" \
  > /dev/null 2>&1
$B/simulate --model models/conner_flap_ase_freeplay.json --speed 15 --input gust-1cos --gust-length 1.5 \
  --gust-velocity 0.3 --duration 3 --controller models/controllers/conner_flap_suppression.json \
  --out "$OUT/freeplay_closed.mcap" --plot "$P/section_simulate_freeplay_closed.svg" > /dev/null
rm -f "$OUT"/*.mcap
echo "== the plots in headless Chromium"
NODE_PATH="$DRIVER/node_modules" node tests/plots/check_plots.js --png="$OUT/png" "$P"/*.svg

echo "== the check's own test: main's Goland simulate plot before issue 34 must fail"
if NODE_PATH="$DRIVER/node_modules" node tests/plots/check_plots.js \
  tests/plots/fixtures/goland_simulate_main.svg > "$OUT/fixture.txt"; then
  cat "$OUT/fixture.txt"
  echo "the layout check passed the plot it must fail" >&2
  exit 1
fi
grep -q "outside the viewBox" "$OUT/fixture.txt" || { cat "$OUT/fixture.txt"; exit 1; }
head -3 "$OUT/fixture.txt"
echo "   (failed, as it should)"
# And a plot of ours gone wrong (fixtures/broken_legend.svg, written by hand): a legend taller
# than its column, a label leaving its box.
if NODE_PATH="$DRIVER/node_modules" node tests/plots/check_plots.js \
  tests/plots/fixtures/broken_legend.svg > "$OUT/broken.txt"; then
  cat "$OUT/broken.txt"
  echo "the layout check passed a legend larger than its column" >&2
  exit 1
fi
grep -q "larger than its column" "$OUT/broken.txt" && grep -q "leaves its box" "$OUT/broken.txt" \
  || { cat "$OUT/broken.txt"; exit 1; }
echo "   tests/plots/fixtures/broken_legend.svg failed, as it should"

if [ -n "${DOCS_IMG:-}" ]; then
  echo "== PNGs for docs/plots.md in $DOCS_IMG"
  mkdir -p "$DOCS_IMG"
  for f in goland_simulate goland_flutter goland_frf section_simulate section_flutter section_frf; do
    "$PYTHON" - "$OUT/png/$f.png" "$DOCS_IMG/plot_$f.png" <<'PY'
import sys
from PIL import Image
im = Image.open(sys.argv[1]).convert("RGB")
if im.height > 1300:  # the first rows of a tall FRF plot: the physical outputs
    im = im.crop((0, 0, im.width, 1000))
im.quantize(colors=48, method=Image.Quantize.MEDIANCUT).save(sys.argv[2], optimize=True)
PY
    ls -l "$DOCS_IMG/plot_$f.png" | awk '{print "   " $5 " bytes " $9}'
  done
fi
echo "plots in $P, screenshots in $OUT/png"
