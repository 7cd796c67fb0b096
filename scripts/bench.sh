#!/usr/bin/env bash
# Builds and runs every benchmark (bench/bench_*.cpp), one core each, and records what each prints
# (JSON) in bench/results/<name>.json.  scripts/bench.sh [name…] runs only those; render_codecs is
# bench_render's per-codec plate figures (bench_render codecs).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/build.sh >/dev/null
names=("$@")
if ((${#names[@]} == 0)); then
  for f in bench/bench_*.cpp; do n=$(basename "$f" .cpp); names+=("${n#bench_}"); done
  names+=(render_codecs)
fi
mkdir -p bench/results
for n in "${names[@]}"; do
  echo "== bench_$n" >&2
  if [[ $n == render_codecs ]]; then cmd=(build/bench/bench_render codecs); else cmd=("build/bench/bench_$n"); fi
  taskset -c 0 "${cmd[@]}" > "bench/results/$n.json.tmp"
  mv "bench/results/$n.json.tmp" "bench/results/$n.json"
  cat "bench/results/$n.json"
done
