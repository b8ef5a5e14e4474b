#!/usr/bin/env bash
# Byte-for-byte comparison of the files two builds write (MCAP logs, Foxglove layouts, SVG plots,
# CSV tables) on every shipped model: for refactors of the output layer, whose files must not
# change (issue 32).
#
#     bash benches/compare_files.sh OLD_BIN_DIR NEW_BIN_DIR [WORK_DIR]
#
# Each build runs the same commands in the same directory (WORK_DIR/run, so that any path a file
# records is the same), whose files are then moved to WORK_DIR/old or WORK_DIR/new and compared
# with `cmp`. Exit status 1 if any file differs or exists for one build only. With REUSE_OLD=1
# an existing WORK_DIR/old is kept (only the new build runs).
set -uo pipefail
old="$(realpath "$1")"; new="$(realpath "$2")"; work="${3:-$(mktemp -d)}"
cd "$(dirname "$0")/.."
mkdir -p "$work"; work="$(realpath "$work")"
if [ "${REUSE_OLD:-0}" = 1 ] && [ -d "$work/old" ]; then sides="new"; else sides="old new"; rm -rf "$work/old"; fi
rm -rf "$work/new" "$work/run"

mid() { python3 -c "import json,sys; s=json.load(open(sys.argv[1])).get('speeds'); print(round(0.5*(s['start']+s['stop']),6) if s else '')" "$1"; }

commands() {
  local r="$work/run"
  # The CI's logs (.ci/run) and plots (tests/plots/check_plots.sh).
  echo "simulate --speed 25 --out $r/impulse.mcap --plot $r/impulse.svg"
  echo "simulate --speed 20 --input gust-1cos --integrator dopri5 --out $r/gust.mcap"
  echo "simulate --model models/goland.json --speed 130 --input impulse:torsion1 --duration 0.5 --out $r/wing.mcap --plot $r/wing.svg"
  echo "simulate --model models/goland.json --speed 130 --input impulse:torsion1 --duration 3 --plot-outputs modal,lift --plot-scale log --out $r/wing3.mcap --plot $r/wing3.svg"
  echo "simulate --model models/goland.json --speed 100 --input gust-1cos --duration 2 --out $r/wing_gust.mcap --plot $r/wing_gust.svg"
  echo "simulate --speed 15 --input turbulence-vk --duration 2 --out $r/turbulence.mcap --plot $r/turbulence.svg"
  echo "simulate --model models/conner_flap_freeplay.json --speed 18 --out $r/freeplay.mcap --plot $r/freeplay.svg"
  echo "simulate --model models/conner_flap_ase_freeplay.json --speed 15 --input gust-1cos --gust-length 1.5 --gust-velocity 0.3 --duration 3 --controller models/controllers/conner_flap_suppression.json --out $r/freeplay_closed.mcap --plot $r/freeplay_closed.svg"
  echo "flutter --model models/goland.json --quiet --plot-all-modes --damping g --g-limit 0.03 --plot $r/goland_flutter_all.svg"
  echo "frf --speed 15 --out $r/fft.mcap --plot $r/frf.svg --csv $r/frf.csv"
  echo "frf --model models/goland.json --speed 120 --out $r/wing_fft.mcap --plot $r/wing_frf.svg"
  echo "gust --model models/goland.json --speed 100 --plot $r/goland_gust_psd.svg --csv $r/goland_gust.csv"
  echo "gust --speed 15 --tuned --log-dir $r/tuned --plot $r/section_tuned.svg"
  echo "lco --model models/lee_price_wong_cubic.json --speeds 5:9:1 --plot $r/lco.svg --mcap $r/lco.mcap"
  echo "lco --model models/conner_flap_freeplay.json --speeds 6:26:2 --plot $r/section_lco.svg"
  # Every shipped model: the sweep log and V-g plot, a simulation log and plot.
  for m in models/*.json; do
    n="$(basename "$m" .json)"; s="$(mid "$m")"
    echo "flutter --model $m --mcap $r/${n}_sweep.mcap --plot $r/${n}_vg.svg --quiet"
    if [ -n "$s" ]; then
      echo "simulate --model $m --speed $s --duration 0.5 --out $r/${n}_sim.mcap --plot $r/${n}_sim.svg"
    fi
  done
}

for side in $sides; do
  bin="$old"; [ "$side" = new ] && bin="$new"
  mkdir -p "$work/run"
  commands | while read -r cmd args; do
    # shellcheck disable=SC2086
    "$bin/$cmd" $args > "$work/run/stdout_$(echo "$args" | md5sum | cut -c1-8)_$cmd.txt" 2>&1
    echo "exit $?" >> "$work/run/stdout_$(echo "$args" | md5sum | cut -c1-8)_$cmd.txt"
  done
  mv "$work/run" "$work/$side"
done

status=0
files=0
while read -r f; do
  files=$((files + 1))
  if [ ! -e "$work/new/$f" ]; then echo "only old: $f"; status=1; continue; fi
  cmp -s "$work/old/$f" "$work/new/$f" || { echo "DIFFERS: $f"; status=1; }
done < <(cd "$work/old" && find . -type f | sort)
while read -r f; do
  [ -e "$work/old/$f" ] || { echo "only new: $f"; status=1; }
done < <(cd "$work/new" && find . -type f | sort)
echo "$files files compared in $work: $([ $status = 0 ] && echo 'all identical' || echo 'DIFFERENCES')"
exit $status
