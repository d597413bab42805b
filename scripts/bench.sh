#!/usr/bin/env bash
# Benchmarks (figures printed, never asserted). Usage: scripts/bench.sh render|datagen
#   render:  renders/s and Mrays/s at 256x256 and 512x512 on 1 and 2 threads,
#            median of 300 frames, each a new expression and pose.
#   datagen: samples/s of `fxr datagen` with detector landmarks (render + dlib
#            detection + 68-point prediction) and with projected landmarks (no
#            image), with the time split; COUNT samples each (default 3000).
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
  datagen)
    count=${COUNT:-3000}
    tmp=$(mktemp -d)
    trap 'rm -rf "$tmp"' EXIT
    echo "fxr datagen benchmark on $(nproc) cores, $count samples a mode (default config)"
    for mode in detector projected; do
      build/cli/fxr datagen --config configs/datagen.yaml --character "$character" --count "$count" \
        --landmarks "$mode" -o "$tmp/$mode.h5" 2>&1 | grep -E "wrote|time split" | sed "s/^/$mode: /"
    done
    ;;
  *) echo "usage: scripts/bench.sh render|datagen" >&2; exit 2 ;;
esac
