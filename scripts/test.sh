#!/usr/bin/env bash
# Sets up, fetches the real test footage, builds and runs the whole test suite
# (unit, integration, CLI, Blender, real video, live streams, onnxruntime, the
# viewer in headless Chromium, fuzz corpora),
# then builds again with ASan and UBSan (build-asan/) and runs the unit tests,
# the CLI bad-input test and the fuzz corpora under them.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/fetch_media.sh
scripts/fetch_onnxruntime.sh
scripts/fetch_viewer.sh
scripts/build.sh
(cd build && ctest --output-on-failure -j "$(nproc)")
scripts/build.sh build-asan -DFXR_SANITIZE=address,undefined -DFXR_BUILD_BENCH=OFF
cd build-asan
ctest --output-on-failure -j "$(nproc)" -L sanitized
