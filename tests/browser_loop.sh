#!/usr/bin/env bash
# Run the browser tests N times in a row and report passes and failures (not part of CI).
#
#   tests/browser_loop.sh [ROUNDS] [extra pytest arguments...]     (20 rounds by default)
#
# Each round runs every browser test once, i.e. both browser modules: tests/test_browser.py
# (the PosingTool in Voila, JupyterLab 4 and Notebook 7, the Player in Voila, and `sketchrig
# demo`'s kernel cap and culling) and tests/test_browser_articulation.py (the ArticulationTool
# in Voila). Extra arguments go to pytest after those two files, e.g. `-k jupyterlab` to loop
# one test. Every page
# fails its test on a page or console error not listed in tests/browser_support.py
# (KNOWN_ERRORS), so a clean round is also a round without unlisted errors. A flaky round
# is a bug to find (often in the product), never a reason to retry: this script only counts.
#
# SKETCHRIG_ROUND_TIMEOUT (seconds, 1500 by default) ends a round that hangs; it counts as failed.
#
# Output: one line per round (PASS/FAIL, seconds, failed tests), then the totals and the
# longest run of consecutive passes. Each round's full pytest log is kept in
# $SKETCHRIG_ARTIFACTS/browser_loop/round-NN.log (artifacts/ under the repository by
# default). Exit status: 0 when every round passed, 1 otherwise.
#
# Runs from any directory; uses the repository it lives in (PYTHONPATH points at it, so an
# editable install of another worktree does not get tested by mistake).
set -uo pipefail
rounds=${1:-20}
# A round that hangs is ended and counted as failed (the tests' own waits are generous, for a
# loaded machine, but bounded; this bounds what they cannot, e.g. a browser that never returns).
round_timeout=${SKETCHRIG_ROUND_TIMEOUT:-1500}
shift || true
root=$(cd "$(dirname "$0")/.." && pwd)
logs=${SKETCHRIG_ARTIFACTS:-$root/artifacts}/browser_loop
mkdir -p "$logs"
cd "$root"
export PYTHONPATH="$root${PYTHONPATH:+:$PYTHONPATH}"

passes=0 fails=0 streak=0 best=0
for ((round = 1; round <= rounds; round++)); do
  log=$(printf '%s/round-%02d.log' "$logs" "$round")
  start=$(date +%s)
  timeout --kill-after=30 "$round_timeout" python -m pytest tests/test_browser.py tests/test_browser_articulation.py -q -p no:cacheprovider "$@" >"$log" 2>&1
  status=$?
  seconds=$(( $(date +%s) - start ))
  if [ $status -eq 0 ]; then
    passes=$((passes + 1)) streak=$((streak + 1))
    [ $streak -gt $best ] && best=$streak
    printf 'round %2d PASS %4ds  %s\n' "$round" "$seconds" "$(tail -n 1 "$log")"
  else
    fails=$((fails + 1)) streak=0
    failed=$(grep -E '^(FAILED|ERROR) ' "$log" | sed -E 's/^(FAILED|ERROR) tests\/(test_browser[a-z_]*).py::([^ ]+).*/\2::\3/' | tr '\n' ' ')
    [ $status -eq 124 ] && failed="HUNG (ended after ${round_timeout}s) $failed"
    printf 'round %2d FAIL %4ds  %s (log: %s)\n' "$round" "$seconds" "${failed:-status $status}" "$log"
  fi
done
printf '%d rounds: %d passed, %d failed; longest run of consecutive passes: %d\n' "$rounds" "$passes" "$fails" "$best"
[ $fails -eq 0 ]
