#!/usr/bin/env bash
# The main job on built-in defaults: set up, build, import the ICT character and
# render a contact sheet of its 53 expressions and a few head poses.
#   ICT source: $FXR_ICT (default ../shared/assets/ict-facekit.tar.xz, or pass a
#   clone of the ICT-FaceKit repository).
set -euo pipefail
cd "$(dirname "$0")/.."
ict=${FXR_ICT:-../shared/assets/ict-facekit.tar.xz}
scripts/setup.sh
scripts/build.sh
mkdir -p data/characters
build/cli/fxr character import --ict "$ict" -o data/characters/ict.glb
build/cli/fxr render --character data/characters/ict.glb --sheet --size 256 -o data/sheet.png
echo "run: open data/sheet.png"
