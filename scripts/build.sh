#!/usr/bin/env bash
# Configures (once) and builds fxr into build/. Warnings are errors under CI.
set -euo pipefail
cd "$(dirname "$0")/.."
werror=OFF
[ "${CI:-}" = "true" ] && werror=ON
if [ ! -f build/build.ninja ] || [ "$(sed -n 's/^FXR_WERROR:BOOL=//p' build/CMakeCache.txt 2>/dev/null)" != "$werror" ]; then
  cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DFXR_WERROR="$werror" >/dev/null
fi
cmake --build build -j "$(nproc)"
