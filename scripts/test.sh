#!/usr/bin/env bash
# Sets up, fetches the real test footage, builds and runs the whole test suite
# (unit, integration, CLI, Blender, real video, onnxruntime).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/fetch_media.sh
scripts/fetch_onnxruntime.sh
scripts/build.sh
cd build
ctest --output-on-failure -j "$(nproc)"
