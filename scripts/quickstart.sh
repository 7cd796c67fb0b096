#!/usr/bin/env bash
# The README's first command: install what is missing, build, run the main job on the bundled
# default shot (bamboo). Writes EXR plates, a glTF and a USD file under out/.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh
build/tool/dyntex run pipeline_examples/bamboo/bamboo.shot.json --output-dir out/bamboo "$@"
