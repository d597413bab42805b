#!/usr/bin/env bash
# The render CLI end to end: a PNG of the right size, landmarks JSON that
# matches it, the contact sheet, and --help text for every flag.
# Usage: cli_render_outputs.sh FXR CHARACTER.glb WORKDIR CONFIGS_DIR
set -eu
fxr=$1 character=$2 work=$3 configs=$4
rm -rf "$work" && mkdir -p "$work"
fail() { echo "FAIL: $*"; exit 1; }

"$fxr" render --character "$character" --weights jawOpen=0.8,mouthSmileLeft=0.5 --pose=20,5,-3 \
  --size 200 -o "$work/a.png" --landmarks "$work/a.json" --seed 3
python3 - "$work" <<'PY'
import json, struct, sys
work = sys.argv[1]
png = open(work + "/a.png", "rb").read()
assert png[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
w, h = struct.unpack(">II", png[16:24])
assert (w, h) == (200, 200), (w, h)
j = json.load(open(work + "/a.json"))
assert (j["width"], j["height"]) == (200, 200)
assert len(j["landmarks"]) == 68 and len(j["visible"]) == 68 and len(j["vertex"]) == 68
assert set(j["weights"]) == {"jawOpen", "mouthSmileLeft"}, j["weights"]
assert abs(j["weights"]["jawOpen"] - 0.8) < 1e-6 and j["weights"]["mouthSmileLeft"] == 0.5
assert j["pose"] == [20, 5, -3]
for x, y in j["landmarks"]:
    assert 0 <= x < 200 and 0 <= y < 200, (x, y)
# The mouth is open: inner lip 62 above 66 by several pixels at this size.
assert j["landmarks"][66][1] - j["landmarks"][62][1] > 5, j["landmarks"][62]
print("render outputs ok")
PY

"$fxr" render --character "$character" --sheet --size 64 --columns 8 -o "$work/sheet.png"
python3 - "$work/sheet.png" <<'PY'
import struct, sys
png = open(sys.argv[1], "rb").read()
w, h = struct.unpack(">II", png[16:24])
# 53 blendshapes + 7 poses = 60 tiles of 64 px in 8 columns = 8 rows.
assert w == 8 * 64, w
assert h > 8 * 64, h
print("sheet ok", w, h)
PY

# configs/render.yaml documents the built-in defaults: same image either way.
"$fxr" render --character "$character" --size 96 -o "$work/default.png"
"$fxr" render --character "$character" --size 96 -o "$work/config.png" --config "$configs/render.yaml"
cmp -s "$work/default.png" "$work/config.png" || fail "configs/render.yaml differs from the built-in defaults"
# --randomize: the seed changes the picture; the same seed repeats it.
"$fxr" render --character "$character" --size 96 --randomize --seed 1 -o "$work/r1.png"
"$fxr" render --character "$character" --size 96 --randomize --seed 1 -o "$work/r1b.png"
"$fxr" render --character "$character" --size 96 --randomize --seed 2 -o "$work/r2.png"
cmp -s "$work/r1.png" "$work/r1b.png" || fail "same seed, different bytes"
! cmp -s "$work/r1.png" "$work/r2.png" || fail "--randomize ignored the seed"

help=$("$fxr" render --help)
for flag in --character --weights --pose --size --output --landmarks --seed --randomize --config --threads --sheet --columns --draw-landmarks; do
  grep -q -- "$flag" <<<"$help" || fail "render --help lacks $flag"
done
"$fxr" character import --help | grep -q -- "--identity-sigma" || fail "import --help lacks --identity-sigma"
"$fxr" --help | grep -q "render" || fail "fxr --help lacks render"
echo "cli outputs ok"
