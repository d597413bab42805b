#!/usr/bin/env bash
# Configures (once) and builds fxr: scripts/build.sh [DIR [CMAKE_OPTION...]]
# into DIR (default build/). Warnings are errors under CI.
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-build}
shift $(( $# > 0 ? 1 : 0 ))
werror=OFF
[ "${CI:-}" = "true" ] && werror=ON
if [ ! -f "$dir/build.ninja" ] || [ "$(sed -n 's/^FXR_WERROR:BOOL=//p' "$dir/CMakeCache.txt" 2>/dev/null)" != "$werror" ]; then
  cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=Release -DFXR_WERROR="$werror" "$@" >/dev/null
fi
cmake --build "$dir" -j "$(nproc)"
