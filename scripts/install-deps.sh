#!/usr/bin/env bash
# Installs whatever dyntex needs that is missing; safe to run again (idempotent).
#   scripts/install-deps.sh          build dependencies (Debian 12 packages)
#   scripts/install-deps.sh --tests  also the reference tools the tests check outputs with:
#                                    Khronos glTF-Validator (npm), Pixar's usd-core and Pillow (PyPI, venv)
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(
  build-essential cmake ninja-build pkg-config
  libopenimageio-dev openimageio-tools      # image I/O, PSD layers; oiiotool for tests
  libopencolorio-dev                        # colour management
  libopenexr-dev openexr libimath-dev       # EXR plates; exrheader and exr2aces for tests
  libtinygltf-dev libglm-dev                # glTF writer; vector maths
  libgtest-dev libgmock-dev                 # tests
  nlohmann-json3-dev libvalijson-dev        # JSON and JSON Schema validation
  libcli11-dev                              # command line
  libkissfft-dev                            # FFT (BSD; FFTW is GPL)
  zlib1g-dev                                # crc32 for the .usdz package writer
  fonts-dejavu-core                         # the previews' burn-in text (DejaVu Sans)
)
TEST_PACKAGES=(nodejs npm python3 python3-venv)

want=("${PACKAGES[@]}")
[[ "${1:-}" == "--tests" ]] && want+=("${TEST_PACKAGES[@]}")

missing=()
for p in "${want[@]}"; do
  # A tool already on PATH (node, npm, python3 from another install) counts as present.
  case "$p" in
    nodejs) command -v node >/dev/null && continue ;;
    npm) command -v npm >/dev/null && continue ;;
    python3) command -v python3 >/dev/null && continue ;;
  esac
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "install-deps: installing ${missing[*]}"
  SUDO=""; [[ $(id -u) -ne 0 ]] && SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

if [[ "${1:-}" == "--tests" ]]; then
  mkdir -p .tools
  # glTF-Validator, pinned in tests/interop/package.json.
  if [[ ! -f .tools/node_modules/gltf-validator/package.json ]]; then
    echo "install-deps: installing gltf-validator (npm)"
    cp tests/interop/package.json .tools/package.json
    (cd .tools && npm install --no-audit --no-fund --silent >/dev/null)
  fi
  # Pixar's USD for Python, pytest, and Pillow (an independent GIF/PNG decoder), in a venv of our own.
  if [[ ! -x .tools/venv/bin/python ]] || ! .tools/venv/bin/python -c "import pxr.Usd, pytest, numpy, PIL" 2>/dev/null; then
    echo "install-deps: installing usd-core, pytest, numpy, pillow (PyPI) into .tools/venv"
    python3 -m venv .tools/venv
    .tools/venv/bin/python -m pip install -q --disable-pip-version-check -r tests/interop/requirements.txt
  fi
fi
