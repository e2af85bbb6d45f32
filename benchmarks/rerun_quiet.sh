#!/usr/bin/env bash
# The speed benchmarks to re-run on the final code, one after another, on a quiet machine.
#
# Their figures are times, so each must run alone: nothing else on the machine, no `nice`, one
# benchmark at a time. Each writes its results file with the provenance block (commit, date, the load
# at its start and end, the command), so the load it ran under is on record. The durations are
# estimates for an idle 2-core machine, from each program's previous run (its results file's header
# and the commit that landed it); the whole list takes about 50 minutes.
#
#     bash benchmarks/rerun_quiet.sh            # every benchmark, in order
#     bash benchmarks/rerun_quiet.sh timing     # the ones whose name contains a word
#
# Afterwards `rx200-opt bench stale` lists what is still stale, and the README's "What it measures"
# table takes the new figures (each row links to its results file).
set -euo pipefail
cd "$(dirname "$0")/.."
export PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}"

# name | about [min] | command
BENCHMARKS=(
  # planner benchmark: 75 problems x 7 planners x 10 runs on 2 workers (923 s when last run idle).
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

want="${1:-}"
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
