#!/usr/bin/env bash
# A character fxr did not make: headless Blender re-meshes the test's ICT
# character (scripts/remesh_character.py: another vertex count, order and
# faces, helper meshes dropped, materials and some shape keys renamed, two
# dropped, its skin textured), and
# fxr imports it with --gltf, finds its landmarks on renders, trains on it and
# drives it. Checked: what the import reports (parts, names, the unknown
# target, a --names map, the texture as Blender wrote it and drawn),
# landmarks printed and overridden, ICT's model
# driving it by name (the reading is the same bytes whichever avatar is
# driven, the glb animates the new character's targets, a missing shape is
# dropped with one warning), and the chain on it: datagen, train, ONNX,
# retarget with preview and glb, evaluate, its model driving ICT; bad input
# in one line.
# Usage: cli_other_character.sh FXR CHARACTER RUN VIDEO WORKDIR CONFIGS SCRIPTS
set -u
fxr=$1 character=$2 model=$3 video=$4 work=$5 configs=$6 scripts=$7
source "$(dirname "$0")/cli_lib.sh"
[ -f "$model/model.json" ] || fail "$model: no run (cli_retarget trains it)"
command -v blender >/dev/null || fail "blender is not installed (scripts/setup.sh installs it)"
rm -rf "$work" && mkdir -p "$work"
blender -b --factory-startup --python-exit-code 1 --python "$scripts/remesh_character.py" -- "$character" \
  "$work/other.glb" >"$work/blender.log" 2>&1 || { tail -20 "$work/blender.log"; fail "blender re-mesh"; }
grep -q "^remeshed: " "$work/blender.log" || fail "blender made no character"

# Import: parts and names as reported; the unknown shape key left out.
"$fxr" character import --gltf "$work/other.glb" -o "$work/plain.glb" --no-identity-modes 2>"$work/import.log" ||
  { cat "$work/import.log"; fail "import --gltf"; }
for want in "part face <- Head/" "part sclera_left <- Head/head.001/Eyeball" "part iris_right <- " \
    "part eye_socket_left <- Head/head.001/EyeSocket:" "part eye_socket_right <- " \
    "part eyelashes_left <- " "50 targets fxr drives:" "eyeBlink_L->eyeBlinkLeft" "ARKit_jawOpen->jawOpen" \
    "MouthSmileLeft->mouthSmileLeft" "1 targets left out (no fxr name; map them with --names): Brow_Angry_L" \
    "4 ARKit shapes the character lacks: browDownLeft, mouthDimpleLeft, mouthDimpleRight, tongueOut" "dlib found the face in 21 of 21 renders"; do
  grep -qF "$want" "$work/import.log" || { cat "$work/import.log"; fail "import log lacks '$want'"; }
done
printf 'Brow_Angry_L: browDownLeft\n' > "$work/names.yaml"
"$fxr" character import --gltf "$work/other.glb" --names "$work/names.yaml" -o "$work/other_c.glb" \
  --preview "$work/landmarks.png" 2>"$work/import2.log" || { cat "$work/import2.log"; fail "import --names"; }
grep -qF "Brow_Angry_L->browDownLeft" "$work/import2.log" || fail "the --names map was not applied"
info=$("$fxr" character info "$work/other_c.glb")
vertices=$(echo "$info" | sed -n 's/.*: \([0-9]*\) vertices.*/\1/p' | head -1)
[ "$vertices" -gt 10000 ] && [ "$vertices" -lt 20000 ] || fail "re-meshed character has $vertices vertices"
[ "$("$fxr" character info "$work/other_c.glb" --names | wc -l)" = 51 ] || fail "expected 51 targets"
echo "$info" | grep -q "^identity modes: 12$" || fail "expected fxr's 12 geometric identity modes"
"$fxr" character info "$work/plain.glb" | grep -q "^identity modes: 0$" || fail "--no-identity-modes kept modes"
size=$(python3 -c "import struct,sys; d=open(sys.argv[1],'rb').read(24); print(*struct.unpack('>II', d[16:24]))" "$work/landmarks.png")
[ "$size" = "1152 384" ] || fail "landmark preview is $size"
printf 'Brow_Angry_L: browDownLeft\nBrow_Sad_L: browInnerUpLeft\n' > "$work/names_bad.yaml"
expect_error "names map naming no target" "--names: 'Brow_Sad_L' is no morph target of" "$work/bad.glb" \
  "$fxr" character import --gltf "$work/other.glb" --names "$work/names_bad.yaml" -o "$work/bad.glb"
echo "ok: import --gltf: $vertices vertices, 51 targets, landmarks placed"

# Its skin texture (two skin tones, the character's right half redder) comes
# along as Blender wrote it, and the renderer draws it there.
grep -qE "part face <- Head/head.001/Skin: [0-9]+ vertices, base colour texture 0" "$work/import.log" ||
  fail "the import log does not name the skin's texture"
"$fxr" character info "$work/other_c.glb" | grep -qF "0: image/png, " || fail "character info lists no texture"
"$fxr" character info "$work/other_c.glb" | grep -qF "face (base colour) skin (base colour)" ||
  fail "character info: the texture is not the skin's"
"$fxr" render --character "$work/other_c.glb" --size 384 -o "$work/textured.png" 2>/dev/null || fail "render the textured head"
/usr/bin/python3 - "$work/other.glb" "$work/other_c.glb" "$work/textured.png" <<'PY' || fail "the skin texture"
import json, struct, sys
import cv2
def images(path):  # the bytes of each image in a GLB
    d = open(path, "rb").read()
    n = struct.unpack_from("<I", d, 12)[0]
    doc, binary = json.loads(d[20:20 + n]), d[28 + n:]
    views = [doc["bufferViews"][i["bufferView"]] for i in doc["images"]]
    return [binary[v.get("byteOffset", 0):v.get("byteOffset", 0) + v["byteLength"]] for v in views]
assert images(sys.argv[1]) == images(sys.argv[2]), "the texture's bytes changed on import"
im = cv2.imread(sys.argv[3]).astype(float)
h, w = im.shape[:2]
def red_over_green(x0, x1):  # the cheeks' band, one side of the face
    p = im[int(h * 0.45):int(h * 0.6), int(w * x0):int(w * x1)].reshape(-1, 3)
    return p[:, 2].mean() / p[:, 1].mean()
right, left = red_over_green(0.30, 0.45), red_over_green(0.55, 0.70)  # the character's right is the image's left
print("textured skin: red / green %.2f on the character's right cheek, %.2f on the left" % (right, left))
assert right > left + 0.15, (right, left)
PY

# Landmarks: 68 ids on the mesh, an override by vertex id, bad overrides.
"$fxr" character landmarks "$work/other_c.glb" > "$work/ids.txt" || fail "character landmarks"
[ "$(wc -l < "$work/ids.txt")" = 68 ] || fail "expected 68 landmark lines"
awk -v n="$vertices" '$2 >= n { exit 1 }' "$work/ids.txt" || fail "a landmark id beyond the mesh"
echo '{"landmarks": {"30": 7}}' > "$work/over.json"
"$fxr" character landmarks "$work/other_c.glb" --landmarks "$work/over.json" -o "$work/over.glb" 2>/dev/null ||
  fail "landmark override"
[ "$("$fxr" character landmarks "$work/over.glb" | sed -n 's/^30 //p')" = 7 ] || fail "override not applied"
echo '{"landmarks": {"68": 7}}' > "$work/bad1.json"
expect_error "override index" "\"landmarks\": index 68 is not below 68" "$work/bad.glb" \
  "$fxr" character landmarks "$work/other_c.glb" --landmarks "$work/bad1.json" -o "$work/bad.glb"
echo "{\"landmarks\": {\"3\": $vertices}}" > "$work/bad2.json"
expect_error "override vertex" "expected a vertex id below $vertices" "$work/bad.glb" \
  "$fxr" character landmarks "$work/other_c.glb" --landmarks "$work/bad2.json" -o "$work/bad.glb"
expect_error "not glTF" "not a valid glTF file" "$work/bad.glb" \
  "$fxr" character import --gltf "$work/ids.txt" -o "$work/bad.glb"
expect_error "both sources" "give --ict DIR|ARCHIVE or --gltf FILE (one)" "$work/bad.glb" \
  "$fxr" character import --gltf "$work/other.glb" --ict x -o "$work/bad.glb"

# ICT's model drives it by name: the reading does not depend on the avatar.
ffmpeg -loglevel error -i "$video" -frames:v 40 -an -c:v libx264 -pix_fmt yuv420p "$work/clip.mp4" || fail "clip"
"$fxr" retarget --model "$model" --input "$work/clip.mp4" -o "$work/ict.csv" 2>/dev/null || fail "retarget"
"$fxr" retarget --model "$model" --input "$work/clip.mp4" --character "$work/other_c.glb" --character "$character" \
  -o "$work/other.csv" --glb "$work/other_anim.glb" --preview "$work/other.mp4" 2>"$work/drive.log" ||
  { cat "$work/drive.log"; fail "retarget --character other"; }
cmp -s "$work/ict.csv" "$work/other.csv" || fail "the reading changed with the avatar"
[ "$(grep -c "lacks 2 of the model's 53 shapes; they are dropped: mouthDimpleLeft, mouthDimpleRight" "$work/drive.log")" = 1 ] ||
  { cat "$work/drive.log"; fail "expected one warning for the shapes the re-meshed character lacks"; }
python3 - "$work/other_anim.glb" "$vertices" <<'PY' || fail "the glb does not animate the re-meshed character"
import json, struct, sys
d = open(sys.argv[1], 'rb').read()
n = struct.unpack('<I', d[12:16])[0]
j = json.loads(d[20:20 + n])
mesh = j['meshes'][0]
assert len(mesh['extras']['targetNames']) == 51, len(mesh['extras']['targetNames'])
assert j['accessors'][mesh['primitives'][0]['attributes']['POSITION']]['count'] == int(sys.argv[2])
paths = sorted(c['target']['path'] for c in j['animations'][0]['channels'])
assert paths == ['rotation', 'weights'], paths
PY
"$fxr" retarget --model "$model" --input "$work/clip.mp4" --character "$work/plain.glb" -o "$work/plain.csv" \
  2>"$work/drop.log" || fail "retarget a character lacking a shape"
[ "$(grep -c "lacks 3 of the model's 53 shapes; they are dropped: browDownLeft, mouthDimpleLeft, mouthDimpleRight" "$work/drop.log")" = 1 ] ||
  { cat "$work/drop.log"; fail "expected one warning for the dropped shape"; }
echo "ok: ICT's model drives the re-meshed character by name (same reading, glb of its 51 targets)"

# The chain on the new character.
fast_datagen_config "$work/datagen.yaml"
"$fxr" datagen --config "$work/datagen.yaml" --character "$work/other_c.glb" --count 600 -o "$work/d.h5" \
  >/dev/null 2>"$work/datagen.log" || { tail -3 "$work/datagen.log"; fail "datagen on the new character"; }
grep -q "no identity modes" "$work/datagen.log" && fail "identity: warned with modes"
grep -q "identity sigma 1)" "$work/datagen.log" || fail "identity: the new faces are not drawn"
"$fxr" datagen --config "$work/datagen.yaml" --character "$work/plain.glb" --count 20 -o "$work/plain.h5" \
  >/dev/null 2>"$work/datagen2.log" || fail "datagen without identity modes"
grep -q "no identity modes (only an ICT or --gltf import has them)" "$work/datagen2.log" || fail "identity: no warning"
printf 'regions: %s/regions.yaml\n' "$configs" > "$work/train.yaml"
"$fxr" train --data "$work/d.h5" --config "$work/train.yaml" --epochs 3 --landmarks projected --out "$work/run" \
  --character "$work/other_c.glb" >/dev/null 2>"$work/train.log" || { tail -3 "$work/train.log"; fail "train"; }
"$fxr" export-onnx --model "$work/run" -o "$work/run/model.onnx" >/dev/null 2>&1 || fail "export-onnx"
"$fxr" retarget --model "$work/run" --input "$work/clip.mp4" -o "$work/own.csv" --glb "$work/own.glb" \
  --preview "$work/own.mp4" --refine none 2>"$work/own.log" || { tail -3 "$work/own.log"; fail "retarget own model"; }
[ "$(head -1 "$work/own.csv" | tr ',' '\n' | grep -c 'browDownLeft\|mouthSmileLeft\|jawOpen')" = 3 ] ||
  fail "the new character's CSV lacks its targets"
[ "$(wc -l < "$work/own.csv")" = 41 ] || fail "expected 40 frames"
"$fxr" evaluate --model "$work/run" --input "$work/clip.mp4" --every 0 --refine none -o "$work/eval.md" \
  >/dev/null 2>&1 || fail "evaluate"
grep -q "r jaw" "$work/eval.md" || fail "evaluate wrote no track figures"
# And its model drives ICT, the other way round.
"$fxr" retarget --model "$work/run" --input "$work/clip.mp4" --character "$character" -o "$work/to_ict.csv" \
  --glb "$work/to_ict.glb" --refine none 2>"$work/to_ict.log" || { tail -3 "$work/to_ict.log"; fail "drive ICT"; }
cmp -s "$work/own.csv" "$work/to_ict.csv" || fail "the reading changed with the avatar (ICT)"
grep -q "lacks" "$work/to_ict.log" && fail "ICT has every shape of the re-meshed character's model"
echo "ok: datagen, train, onnx, retarget, evaluate on the re-meshed character; its model drives ICT"
