#!/usr/bin/env bash
# Installs every system package llanim needs with apt-get. Idempotent: when everything is
# already installed it only runs dpkg-query and returns in about a second.
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build pkg-config
  libtorch-dev            # LibTorch 1.13 (CPU): tensors, autograd, nn modules, c10d/Gloo
  libopenblas0-openmp     # fast BLAS for LibTorch; the reference BLAS is ~15x slower
  libgloo-dev             # Gloo headers for c10d::ProcessGroupGloo (multi-process training)
  libsentencepiece-dev    # Llama-2 BPE tokenizer (loaded through a dlopen'd shim, docs/platform.md)
  libsndfile1-dev         # WAV/FLAC reading and writing
  libsamplerate0-dev      # resampling audio to 16 kHz
  libyaml-cpp-dev         # YAML configs
  libspdlog-dev           # logging
  libgtest-dev            # unit tests (one GoogleTest binary; GMock is not used)
  libcli11-dev            # command-line parsing
  nlohmann-json3-dev      # JSON (indexes, metrics, manifests)
  espeak-ng               # speech-like audio for the synthetic corpus; spoken test sentences for the speech tests and `bench align`
  libpocketsphinx-dev     # word timings from speech: forced alignment and recognition (data/speech/, docs/speech.md)
  pocketsphinx-en-us      # its en-us acoustic model, CMU dictionary and n-gram language models
  pocketsphinx-testdata   # optional: recorded utterances with transcripts for `llanim bench align`
  chromium                # headless browser for the tests of the report and study pages
  ffmpeg                  # `llanim render`: H.264 (libx264) + AAC encoding of the rendered frames into MP4; ffprobe for its tests
  clang libclang-rt-14-dev  # fuzz targets (scripts/fuzz.sh): libFuzzer, AddressSanitizer, UBSan
  time bc                 # GNU time and bc: wall time and peak memory per stage in scripts/rehearsal.sh
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  SUDO=""
  if [ "$(id -u)" != 0 ]; then SUDO="sudo"; fi
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# LibTorch uses whatever libblas.so.3 points to: make sure it is OpenBLAS (OpenMP build).
if command -v update-alternatives >/dev/null 2>&1; then
  arch=$(dpkg-architecture -qDEB_HOST_MULTIARCH 2>/dev/null || echo x86_64-linux-gnu)
  cur=$(update-alternatives --query "libblas.so.3-${arch}" 2>/dev/null | awk '/^Value:/{print $2}')
  want=$(update-alternatives --list "libblas.so.3-${arch}" 2>/dev/null | grep openblas-openmp | head -n1 || true)
  if [ -n "$want" ] && [ "$cur" != "$want" ]; then
    ${SUDO:-} update-alternatives --set "libblas.so.3-${arch}" "$want" >/dev/null
  fi
  wantl=$(update-alternatives --list "liblapack.so.3-${arch}" 2>/dev/null | grep openblas-openmp | head -n1 || true)
  curl_=$(update-alternatives --query "liblapack.so.3-${arch}" 2>/dev/null | awk '/^Value:/{print $2}')
  if [ -n "$wantl" ] && [ "$curl_" != "$wantl" ]; then
    ${SUDO:-} update-alternatives --set "liblapack.so.3-${arch}" "$wantl" >/dev/null
  fi
fi
# Node packages of the web pages (web/package.json: three.js, esbuild, playwright-core), with the
# machine's npm; reinstalled only when web/package-lock.json changes.
here=$(cd "$(dirname "$0")/.." && pwd)
if ! command -v npm >/dev/null 2>&1; then
  echo "setup: installing nodejs and npm (for the report and study pages)"
  SUDO=""
  if [ "$(id -u)" != 0 ]; then SUDO="sudo"; fi
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends nodejs npm
fi
stamp="$here/web/node_modules/.llanim-package-lock.json"
if [ ! -f "$stamp" ] || ! cmp -s "$here/web/package-lock.json" "$stamp"; then
  echo "setup: installing the web pages' npm packages (web/package-lock.json)"
  (cd "$here/web" && npm ci --no-audit --no-fund --loglevel=error)
  cp "$here/web/package-lock.json" "$stamp"
fi
echo "setup: all system packages present"
