#!/usr/bin/env bash
# Bad input to the fxr CLI: one clear line on stderr naming the problem, a
# non-zero exit, and no output file left behind (nor an old one damaged).
# Usage: cli_bad_input.sh FXR CHARACTER.glb WORKDIR
set -u
fxr=$1 character=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
failures=0

# expect_error DESCRIPTION EXPECTED_SUBSTRING OUTPUT_FILE -- command...
expect_error() {
  local what=$1 want=$2 out=$3
  shift 4
  local err rc lines
  err=$("$@" 2>&1 >/dev/null)
  rc=$?
  lines=$(printf '%s\n' "$err" | grep -c .)
  if [ "$rc" -eq 0 ]; then
    echo "FAIL: $what: exit 0"; failures=$((failures + 1)); return
  fi
  if [ "$lines" -ne 1 ]; then
    echo "FAIL: $what: expected one line of error, got $lines:"; printf '%s\n' "$err"; failures=$((failures + 1)); return
  fi
  case "$err" in
    *"$want"*) ;;
    *) echo "FAIL: $what: '$err' does not mention '$want'"; failures=$((failures + 1)); return ;;
  esac
  if [ -n "$out" ] && [ -e "$out" ]; then
    echo "FAIL: $what: left $out behind"; failures=$((failures + 1)); return
  fi
  if ls -a "$work" | grep -q '\.tmp-'; then
    echo "FAIL: $what: temporary file left in $work"; failures=$((failures + 1)); return
  fi
  echo "ok: $what -> $err"
}

printf 'not an archive' > "$work/corrupt.tar.xz"
head -c 100000 "$character" > "$work/truncated.glb"
printf 'glTF\x02\x00\x00\x00garbage' > "$work/garbage.glb"
mkdir -p "$work/empty-dir"
printf 'camera:\n  fov_y_dge: 12\n' > "$work/badkey.yaml"
printf 'image: [unclosed\n' > "$work/badyaml.yaml"
# A valid glTF with a triangle and no morph targets.
cat > "$work/plain.gltf" <<'GLTF'
{"asset":{"version":"2.0"},
 "buffers":[{"byteLength":48,"uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAAAAAAEAAAACAAAA"}],
 "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36},{"buffer":0,"byteOffset":36,"byteLength":12}],
 "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]},
              {"bufferView":1,"componentType":5125,"count":3,"type":"SCALAR"}],
 "meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1}]}],
 "nodes":[{"mesh":0}],"scenes":[{"nodes":[0]}],"scene":0}
GLTF

o=$work/out.glb
expect_error "missing archive" "no such file or directory" "$o" -- "$fxr" character import --ict "$work/nope.tar.xz" -o "$o"
expect_error "corrupt archive" "not a readable archive" "$o" -- "$fxr" character import --ict "$work/corrupt.tar.xz" -o "$o"
expect_error "not an ICT directory" "not an ICT-FaceKit directory" "$o" -- "$fxr" character import --ict "$work/empty-dir" -o "$o"
expect_error "bad identity" "--identity" "$o" -- "$fxr" character import --ict "$work/empty-dir" -o "$o" --identity nobody
expect_error "unwritable import output" "does not exist" "" -- "$fxr" character import --ict "$work/corrupt.tar.xz" -o /nonexistent-dir/ict.glb

p=$work/out.png
expect_error "missing character" "no such file" "$p" -- "$fxr" render --character "$work/nope.glb" -o "$p"
s="$work/skin.glb"
expect_error "skin of a missing character" "no such file" "$s" -- "$fxr" character skin "$work/nope.glb" -o "$s"
expect_error "skin texture too small" "--width" "$s" -- "$fxr" character skin "$character" -o "$s" --width 8
expect_error "negative mottling" "--mottling" "$s" -- "$fxr" character skin "$character" -o "$s" --mottling -1
"$fxr" character skin "$character" -o "$work/painted.glb" --width 64 --height 64 >/dev/null 2>&1
expect_error "skin over a textured character" "has textures of its own" "$s" -- "$fxr" character skin "$work/painted.glb" -o "$s"
# The painted character's textures damaged: the signature, the size, the data after the header.
python3 - "$work" <<'PY'
import sys
work = sys.argv[1]
b = open(work + "/painted.glb", "rb").read()
at = b.index(b"\x89PNG\r\n\x1a\n")
open(work + "/tex_signature.glb", "wb").write(b[:at] + b"GARBAGE!" + b[at + 8:])
open(work + "/tex_size.glb", "wb").write(b[:at + 16] + bytes(8) + b[at + 24:])
open(work + "/tex_data.glb", "wb").write(b[:at + 33] + bytes(40) + b[at + 73:])
PY
expect_error "texture not an image" "texture image 0 is neither PNG nor JPEG" "$p" -- "$fxr" render --character "$work/tex_signature.glb" -o "$p"
expect_error "texture of no size" "texture image 0 is 0 x 0 pixels" "$p" -- "$fxr" render --character "$work/tex_size.glb" -o "$p"
expect_error "texture unreadable" "texture 0 (image/png, 5698 bytes): not a readable PNG or JPEG image" "$p" -- "$fxr" render --character "$work/tex_data.glb" -o "$p"
expect_error "truncated character" "not a valid glTF" "$p" -- "$fxr" render --character "$work/truncated.glb" -o "$p"
expect_error "garbage character" "not a valid glTF" "$p" -- "$fxr" render --character "$work/garbage.glb" -o "$p"
expect_error "glTF without morph targets" "no morph targets" "$p" -- "$fxr" render --character "$work/plain.gltf" -o "$p"
expect_error "unknown blendshape" "unknown blendshape 'jawOpn'" "$p" -- "$fxr" render --character "$character" --weights jawOpn=0.5 -o "$p"
expect_error "weight above 1" "outside [0,1]" "$p" -- "$fxr" render --character "$character" --weights jawOpen=1.5 -o "$p"
expect_error "negative weight" "outside [0,1]" "$p" -- "$fxr" render --character "$character" --weights jawOpen=-0.2 -o "$p"
expect_error "non-numeric weight" "is not a number" "$p" -- "$fxr" render --character "$character" --weights jawOpen=wide -o "$p"
expect_error "non-numeric pose" "--pose" "$p" -- "$fxr" render --character "$character" --pose a,b,c -o "$p"
expect_error "short pose" "--pose" "$p" -- "$fxr" render --character "$character" --pose 10,5 -o "$p"
expect_error "pose out of range" "within [-90, 90]" "$p" -- "$fxr" render --character "$character" --pose 120,0,0 -o "$p"
expect_error "unwritable render output" "does not exist" "" -- "$fxr" render --character "$character" -o /nonexistent-dir/x.png
expect_error "unwritable landmarks output" "does not exist" "$p" -- "$fxr" render --character "$character" -o "$p" --landmarks /nonexistent-dir/x.json
expect_error "output not png" "must be a .png" "" -- "$fxr" render --character "$character" -o "$work/out.jpg"
expect_error "unknown config key" "unknown key 'fov_y_dge'" "$p" -- "$fxr" render --character "$character" --config "$work/badkey.yaml" -o "$p"
expect_error "invalid config yaml" "not valid YAML" "$p" -- "$fxr" render --character "$character" --config "$work/badyaml.yaml" -o "$p"
expect_error "missing config" "no such config file" "$p" -- "$fxr" render --character "$character" --config "$work/none.yaml" -o "$p"
expect_error "config is a folder" "empty-dir: a folder, not a config file" "$p" -- "$fxr" render --character "$character" --config "$work/empty-dir" -o "$p"
expect_error "character is a folder" "empty-dir: a folder, not a file" "$p" -- "$fxr" render --character "$work/empty-dir" -o "$p"
expect_error "dataset is a folder" "empty-dir: a folder, not a file" "" -- "$fxr" train --data "$work/empty-dir" --out "$work/run-from-folder"

expect_error "unknown flag" "fxr: error:" "$p" -- "$fxr" render --character "$character" -o "$p" --bogus
expect_error "bad flag value" "--size" "$p" -- "$fxr" render --character "$character" -o "$p" --size big

# A failed run must not touch an existing output.
printf 'previous result' > "$p"
"$fxr" render --character "$character" --weights jawOpen=2 -o "$p" 2>/dev/null
if [ "$(cat "$p")" != "previous result" ]; then echo "FAIL: a failed render damaged the existing output"; failures=$((failures + 1)); fi

if [ "$failures" -ne 0 ]; then echo "$failures failed"; exit 1; fi
echo "all bad-input cases gave one clear error"
