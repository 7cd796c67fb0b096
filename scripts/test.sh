#!/usr/bin/env bash
# The README's second command: install what is missing (with the reference tools), build, and run
# every test. Exits non-zero on any failure.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh --tests
scripts/build.sh
ctest --test-dir build --output-on-failure --parallel "$(nproc)" --timeout 1200
