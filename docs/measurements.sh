#!/usr/bin/env bash
# Lists what every cross-check of the test suite measures beside the tolerance it enforces
# (the `measured ...` lines of tests/common::within), grouped by test file, as the Markdown of
# docs/validation.md's appendix. Usage: bash docs/measurements.sh > /tmp/measured.md
set -euo pipefail
cd "$(dirname "$0")/.."
for t in tests/*.rs; do
  name=$(basename "$t" .rs)
  lines=$(cargo test --release --quiet --test "$name" -- --nocapture --test-threads 1 2>/dev/null \
    | grep -o 'measured .*(tolerance [^)]*)' || true)
  [ -z "$lines" ] && continue
  echo "### \`$name\`"
  echo
  echo "| check | measured | tolerance |"
  echo "|---|---|---|"
  echo "$lines" | sed -E 's/^measured (.*): ([^ ]+) \(tolerance ([^)]*)\)$/| \1 | \2 | \3 |/'
  echo
done
