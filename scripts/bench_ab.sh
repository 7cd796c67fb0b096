#!/usr/bin/env bash
# A/B timing of two builds of a frame benchmark on one core, in alternating runs (this VM's speed
# drifts, and now and then a whole process runs ~50 % slow, so compare the minima, not one run).
#   scripts/bench_ab.sh RUNS BENCH_A BENCH_B [ARGS...]
# e.g. scripts/bench_ab.sh 5 /tmp/bench_render.old build/bench/bench_render          (composite only)
#      scripts/bench_ab.sh 3 /tmp/bench_render.old build/bench/bench_render full     (layer parts, vectors)
# Each run is `BENCH profile 15 ARGS...` (bench_render's frame loop: median ms of 15 frames and a
# hash of the last frame, which a speed change must keep). Prints each side's medians, sorted,
# and the hashes seen.
set -euo pipefail
if (($# < 3)); then sed -n '2,9p' "$0"; exit 2; fi
runs=$1 a=$2 b=$3
shift 3
ra=() rb=() ha=() hb=()
for ((i = 0; i < runs; ++i)); do
  read -r ms _ _ _ _ _ _ _ _ h < <(taskset -c 0 "$a" profile 15 "$@")
  ra+=("$ms"); ha+=("$h")
  read -r ms _ _ _ _ _ _ _ _ h < <(taskset -c 0 "$b" profile 15 "$@")
  rb+=("$ms"); hb+=("$h")
done
echo "A ms: $(printf '%s\n' "${ra[@]}" | sort -n | tr '\n' ' ')  hash $(printf '%s\n' "${ha[@]}" | sort -u | tr '\n' ' ')"
echo "B ms: $(printf '%s\n' "${rb[@]}" | sort -n | tr '\n' ' ')  hash $(printf '%s\n' "${hb[@]}" | sort -u | tr '\n' ' ')"
