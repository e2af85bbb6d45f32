#!/usr/bin/env bash
# The speed benchmarks to re-run on the final code, one after another, on a quiet machine.
#
# Their figures are times, so each must run alone: nothing else on the machine, no `nice`, one
# benchmark at a time. Each writes its results file with the provenance block (commit, date, the load
# at its start and end, the command), so the load it ran under is on record. The durations are
# estimates for an idle 2-core machine, from each program's previous run (its results file's header
# and the commit that landed it); the whole list takes about 50 minutes.
#
#     bash benchmarks/rerun_quiet.sh            # every speed benchmark, in order
#     bash benchmarks/rerun_quiet.sh timing     # the ones whose name contains a word
#     bash benchmarks/rerun_quiet.sh light      # the programs whose figures do not depend on the load
#
# The light ones (LIGHT below) measure outcomes, not speed: they go stale when their code changes, not
# with the machine's load, and their durations are those measured on the shared machine at load 7-11.
#
# Afterwards `rx200-opt bench stale` lists what is still stale, and the README's "What it measures"
# table takes the new figures (each row links to its results file).
set -euo pipefail
cd "$(dirname "$0")/.."
export PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}"

# name | about [min] | command
BENCHMARKS=(
  # planner benchmark: 75 problems x 7 planners x 10 runs on 2 workers (923 s when last run idle, before the
  # compiled collision core; the anytime planners spend a fixed check budget, now cheaper: 10-16 min).
  # A fresh sweep: its cells folder (git-ignored) from an earlier run would be refused without --resume,
  # and --resume would reuse cells of older code, so it is removed first.
  "planners|16|rm -rf benchmarks/results/planners/cells && python benchmarks/planners.py --workers 2"
  # compiled planners against OMPL's RRTConnect, 15 problems x 10 runs (under 5 min when last run quiet).
  "planners_compiled|5|python benchmarks/planners_compiled.py --runs 10"
  # trajectory timing on the tuned paths, 10 compute rounds (the two sets ran together in 6 min at load 7-8).
  "timing|4|python benchmarks/timing.py"
  "timing_heldout|4|python benchmarks/timing.py --set heldout"
  # sweep scaling: 2 sweeps x 4 (executor, workers) runs x 3 repetitions (1 repetition: 4 min at load 7-9).
  "sweep_scaling|8|python benchmarks/sweep_scaling.py --repeat 3"
  # camera: the detection time per frame (and the rest of the perception figures), 240 fresh scenes and
  # the development seeds (6.5 min at load 11-17).
  "perception|5|python benchmarks/perception.py"
  # the Dynamixel stream: 60 s at 100 Hz over the emulated bus, then hardware.md from the parts' files.
  "hardware_stream|2|python benchmarks/hardware.py --part stream && python benchmarks/hardware.py --report"
  # replay pages: size and time to the first drawn frame in headless Chromium (1.7 min at load 2-5).
  "viewer|2|python benchmarks/viewer.py --rounds 9 --world mujoco"
)

LIGHT=(
  # every public entry point, 10,000 hostile calls each (9.2 min at load 8-11).
  "light:fuzz|10|python benchmarks/fuzz.py --calls 10000 --seed 0"
  # gravity sag at rest (20 seeded simulators), torques of the task motions, placements (10.5 min).
  "light:dynamics|11|python benchmarks/dynamics.py --seeds 10"
  # the report's tuning claims, 2760 cells (17 min on 1 worker at load 7-10).
  "light:report_tuning|17|rm -rf benchmarks/results/report_tuning/cells && rx200-opt bench sweep benchmarks/sweeps/report_tuning.toml --out benchmarks/results/report_tuning"
  # the example sweep on both executors, one worker each: identical records (10.5 min at load 7-11).
  "light:sweep_example|11|python benchmarks/sweep_scaling.py --sweeps benchmarks/sweeps/example.toml --workers 1 --executors local dask --repeat 1 --out benchmarks/results/sweep_scaling_example.md"
)

want="${1:-}"
if [[ "$want" == light* ]]; then
  BENCHMARKS=("${LIGHT[@]}")
elif [[ -n "$want" ]]; then
  BENCHMARKS+=("${LIGHT[@]}")
fi
for entry in "${BENCHMARKS[@]}"; do
  IFS='|' read -r name minutes command <<<"$entry"
  [[ -z "$want" || "$name" == *"$want"* ]] || continue
  echo "=== $(date -u +%H:%M:%S) $name (about $minutes min): $command"
  echo "    load $(cut -d' ' -f1-3 /proc/loadavg)"
  start=$SECONDS
  bash -c "$command"
  echo "=== $(date -u +%H:%M:%S) $name done in $((SECONDS - start)) s; load $(cut -d' ' -f1-3 /proc/loadavg)"
done
rx200-opt bench stale
