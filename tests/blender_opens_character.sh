#!/usr/bin/env bash
# Blender's own glTF importer opens the character with all its shape keys, in
# order, and reads the same jawOpen displacement fxr wrote.
# Usage: blender_opens_character.sh FXR CHARACTER.glb CHECK_SCRIPT.py
set -eu
fxr=$1 character=$2 script=$3
command -v blender >/dev/null || { echo "FAIL: blender is not installed (scripts/setup.sh installs it)"; exit 1; }
out=$(blender -b --factory-startup -P "$script" -- "$character" 2>&1) || { echo "$out" | tail -20; exit 1; }
got() { echo "$out" | sed -n "s/^fxr_check $1=//p"; }
[ "$(got meshes)" = 1 ] || { echo "FAIL: meshes=$(got meshes)"; echo "$out" | tail -20; exit 1; }
[ "$(got shape_keys)" = 54 ] || { echo "FAIL: shape_keys=$(got shape_keys), expected Basis + 53"; exit 1; }
want_names="Basis,$("$fxr" character info "$character" --names | paste -sd, -)"
[ "$(got names)" = "$want_names" ] || { echo "FAIL: names differ"; echo "blender: $(got names)"; echo "fxr:     $want_names"; exit 1; }
want_jaw=$("$fxr" character info "$character" --max-delta jawOpen)
python3 -c "import sys; a,b=float(sys.argv[1]),float(sys.argv[2]); sys.exit(0 if abs(a-b)<1e-5 else 1)" "$(got jawOpen_max)" "$want_jaw" \
  || { echo "FAIL: jawOpen max displacement blender $(got jawOpen_max) vs fxr $want_jaw"; exit 1; }
echo "blender opened $character: $(got vertices) vertices, $(got shape_keys) shape keys, jawOpen max $(got jawOpen_max) m"
