#!/usr/bin/env bash
# Benchmarks (figures printed, never asserted). Usage: scripts/bench.sh render
#   render: renders/s and Mrays/s at 256x256 and 512x512 on 1 and 2 threads,
#           median of 300 frames, each a new expression and pose.
set -euo pipefail
cd "$(dirname "$0")/.."
what=${1:-render}
scripts/build.sh >/dev/null
character=data/characters/ict.glb
if [ ! -f "$character" ]; then
  mkdir -p data/characters
  build/cli/fxr character import --ict "${FXR_ICT:-../shared/assets/ict-facekit.tar.xz}" -o "$character"
fi
case "$what" in
  render)
    echo "fxr render benchmark on $(nproc) cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs))"
    for size in 256 512; do
      for threads in 1 2; do
        build/bench/fxr_bench "$character" "$size" "$threads" 300
      done
    done
    ;;
  *) echo "usage: scripts/bench.sh render" >&2; exit 2 ;;
esac
