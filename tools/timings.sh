#!/usr/bin/env bash
# Every time README.md states, measured in one run on this machine: the quick study (empty store and
# compile cache, warm compile cache, a rerun), the studies of studies/beyond/, the paper suite, the
# benchmark, the fast test subset and the whole suite. Prints one line per figure and the load average
# before each; writes nothing into the repository (outputs under a temporary folder).
#
#   bash tools/timings.sh            # everything (about 20 minutes on 2 cores)
#   bash tools/timings.sh --no-tests # without the two test runs
set -euo pipefail
cd "$(dirname "$0")/.."
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
export BALANCE_OPT_CACHE="$tmp/cache"

load() { cut -d' ' -f1 /proc/loadavg; }
timed() {  # timed LABEL COMMAND...: wall seconds of COMMAND, with the load average before it
  local label=$1; shift
  local before; before=$(load)
  local t0; t0=$(date +%s.%N)
  "$@" >"$tmp/last.log" 2>&1 || { echo "FAILED: $label"; tail -5 "$tmp/last.log"; exit 1; }
  local t1; t1=$(date +%s.%N)
  printf '%-52s %8.1f s   (load %s before)\n' "$label" "$(echo "$t1 - $t0" | bc)" "$before"
}

echo "machine: $(nproc) cores, $(date -u +%Y-%m-%d), $(python --version 2>&1)"
timed "quick study, empty store and compile cache" balance-opt study studies/quick.yaml --out "$tmp/q1" --no-progress
timed "quick study, warm compile cache" balance-opt study studies/quick.yaml --out "$tmp/q2" --no-progress
timed "quick study, rerun (every task reused)" balance-opt study studies/quick.yaml --out "$tmp/q2" --no-progress
for s in robots fig5_claim foot limits pushes; do
  timed "studies/beyond/$s.yaml" balance-opt study "studies/beyond/$s.yaml" --out "$tmp/beyond-$s" --no-progress
done
timed "studies/paper.yaml (no figures)" balance-opt study studies/paper.yaml --out "$tmp/paper" --no-figures \
  --no-progress
python - "$tmp/paper" <<'EOF'
import csv, sys
from pathlib import Path
rows = [r for r in csv.DictReader(open(Path(sys.argv[1]) / "fig4" / "tables" / "tasks.csv"))
        if r.get("kind") == "pose" and "robust" in r.get("id", "")]
secs = sorted(float(r["seconds"]) for r in rows if r.get("seconds"))
if secs:
    print(f"{'paper suite fig4: robust pose task time':52s} mean {sum(secs) / len(secs):.2f} s, "
          f"{secs[0]:.2f}-{secs[-1]:.2f} s over {len(secs)} poses")
EOF
timed "balance-opt bench" balance-opt bench
sed -n '1,40p' "$tmp/last.log"
if [ "${1:-}" != "--no-tests" ]; then  # the tests with the user's own compile cache, as a developer runs them
  timed "fast test subset (-m 'not slow')" env -u BALANCE_OPT_CACHE python -m pytest -q -n auto -m "not slow" -p no:cacheprovider
  tail -1 "$tmp/last.log"
  timed "whole test suite" env -u BALANCE_OPT_CACHE python -m pytest -q -n auto -p no:cacheprovider
  tail -1 "$tmp/last.log"
fi
