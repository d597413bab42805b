#!/usr/bin/env bash
# fxr view on the model cli_retarget.sh trained: the page for a short clip of
# cap12, opened offline from file:// in headless Chromium (SwiftShader WebGL).
# Checked: no error on the page or its console, the morph weights and the
# head rotation three.js shows at frame N equal the CSV's row N (to 1e-4),
# a screenshot shows the character (and a different face at another frame),
# the page from an existing retarget's CSV and glb is the same page, and a
# textured character's page draws its texture.
# The load time is measured by scripts/bench.sh view, not here.
# Usage: cli_view.sh FXR CHARACTER RUN VIDEO WORKDIR SCRIPTS_DIR
set -u
fxr=$1 character=$2 model=$3 video=$4 work=$5 scripts=$6
source "$(dirname "$0")/cli_lib.sh"
[ -f "$model/model.json" ] || fail "$model: no run (cli_retarget trains it)"
command -v chromium >/dev/null || fail "no chromium (scripts/setup.sh installs it)"
command -v node >/dev/null || fail "no node"
rm -rf "$work" && mkdir -p "$work"
ffmpeg -loglevel error -i "$video" -frames:v 60 -an -c:v libx264 -pix_fmt yuv420p "$work/clip.mp4" || fail "could not cut the clip"

"$fxr" view --model "$model" --input "$work/clip.mp4" -o "$work/view" 2>"$work/view.log" ||
  { cat "$work/view.log"; fail "fxr view --model"; }
for f in index.html viewer.js data.js clip.mp4 anim.csv anim.glb; do [ -s "$work/view/$f" ] || fail "view: no $f"; done

# page FRAME OUT_PREFIX: the page at FRAME through the DevTools protocol
# (scripts/page_check.js): its state, console errors, a screenshot.
page() {
  node "$scripts/page_check.js" "file://$work/view/index.html?frame=$1" "$2.png" 120 >"$2.json" ||
    fail "the page at frame $1: $(cat "$2.json")"
}
page 10 "$work/f10"
page 40 "$work/f40"
/usr/bin/python3 - "$work" <<'PY' || fail "the page at frames 10 and 40"
import csv, json, math, sys
import cv2
import numpy as np
w = sys.argv[1]
rows = list(csv.DictReader(open(f"{w}/view/anim.csv")))
shots = {}
for n in (10, 40):
    got = json.load(open(f"{w}/f{n}.json"))
    s = got["state"]
    assert got["errors"] == [] and s.get("errors") == [], (got["errors"], s.get("errors"))
    assert s["frame"] == n and s["row"] == n, (s["frame"], s["row"])
    r = rows[n]
    assert r["face_found"] == "1", r
    diff = max(abs(s["weights"][k] - float(r[k])) for k in s["weights"] if k in r)
    assert len([k for k in s["weights"] if k in r]) == 53 and diff <= 1e-4, diff
    # The head rotation: R = Ry(yaw) Rx(-pitch) Rz(roll), the CSV's degrees.
    yaw, pitch, roll = (math.radians(float(r[k])) for k in ("yaw", "pitch", "roll"))
    def rot(axis, a):
        c, si = math.cos(a), math.sin(a)
        return {"x": np.array([[1, 0, 0], [0, c, -si], [0, si, c]]), "y": np.array([[c, 0, si], [0, 1, 0], [-si, 0, c]]),
                "z": np.array([[c, -si, 0], [si, c, 0], [0, 0, 1]])}[axis]
    R = rot("y", yaw) @ rot("x", -pitch) @ rot("z", roll)
    qw = math.sqrt(max(0.0, 1 + np.trace(R))) / 2
    q = np.array([(R[2, 1] - R[1, 2]) / (4 * qw), (R[0, 2] - R[2, 0]) / (4 * qw), (R[1, 0] - R[0, 1]) / (4 * qw), qw])
    head = np.array(s["head"])
    assert min(np.abs(head - q).max(), np.abs(head + q).max()) < 1e-3, (head, q)
    # The screenshot: the character fills part of its canvas (background 2b2e33).
    img = cv2.imread(f"{w}/f{n}.png")[:, :, ::-1].astype(int)
    x, y, cw, ch = (int(round(v)) for v in s["canvas"])
    region = img[y:y + ch, x:x + cw]
    figure = (np.abs(region - np.array([0x2b, 0x2e, 0x33])).sum(axis=2) > 40).mean()
    assert 0.05 < figure < 0.8, figure
    shots[n] = region
    print("frame %d: %d weights equal the CSV (max diff %.1e), head rotation matches, character on %.0f%% of its view, "
          "page ready in %.0f ms" % (n, len(s["weights"]), diff, 100 * figure, got["wall_ms"]))
changed = (np.abs(shots[10] - shots[40]).sum(axis=2) > 40).mean()
jaw = [float(rows[n]["jawOpen"]) for n in (10, 40)]
assert changed > 0.002, (changed, jaw)
print("frames 10 and 40 (jawOpen %.2f, %.2f): %.1f%% of the character's pixels differ" % (*jaw, 100 * changed))
PY

# From an existing retarget: the same data.
"$fxr" view --csv "$work/view/anim.csv" --glb "$work/view/anim.glb" --video "$work/clip.mp4" -o "$work/view2" 2>/dev/null ||
  fail "fxr view --csv --glb"
cmp -s <(sed 's/"title":"[^"]*"//' "$work/view/data.js") <(sed 's/"title":"[^"]*"//' "$work/view2/data.js") ||
  fail "view from --csv/--glb differs from view --model"
cmp -s "$work/view/index.html" "$work/view2/index.html" || fail "index.html differs"

# A textured character (issue 24: an imported head keeps its look): fxr's
# painted skin with its base colour swapped for a flat green one, driven
# through retarget's --glb; three.js draws the skin green where the
# untextured page drew it skin-coloured.
"$fxr" character skin "$character" -o "$work/painted.glb" --width 256 --height 128 >/dev/null 2>&1 ||
  fail "fxr character skin"
/usr/bin/python3 - "$work/painted.glb" "$work/green.glb" <<'PY' || fail "could not make the green-skinned character"
import json, struct, sys
import cv2
import numpy as np
data = open(sys.argv[1], "rb").read()
n = struct.unpack_from("<I", data, 12)[0]
doc, binary = json.loads(data[20:20 + n]), data[20 + n + 8:]
skin = next(m for m in doc["materials"] if "baseColorTexture" in m.get("pbrMetallicRoughness", {}))
image = doc["textures"][skin["pbrMetallicRoughness"]["baseColorTexture"]["index"]]["source"]
views = [binary[v.get("byteOffset", 0):v.get("byteOffset", 0) + v["byteLength"]] for v in doc["bufferViews"]]
views[doc["images"][image]["bufferView"]] = cv2.imencode(".png", np.full((128, 256, 3), (40, 200, 40), np.uint8))[1].tobytes()
out = b""
for v, b in zip(doc["bufferViews"], views):
    out += b"\0" * (-len(out) % 4)
    v["byteOffset"], v["byteLength"] = len(out), len(b)
    out += b
out += b"\0" * (-len(out) % 4)
doc["buffers"][0]["byteLength"] = len(out)
j = json.dumps(doc).encode()
j += b" " * (-len(j) % 4)
glb = struct.pack("<4sII", b"glTF", 2, 12 + 8 + len(j) + 8 + len(out)) + struct.pack("<I4s", len(j), b"JSON") + j
open(sys.argv[2], "wb").write(glb + struct.pack("<I4s", len(out), b"BIN\0") + out)
PY
"$fxr" retarget --model "$model" --input "$work/clip.mp4" --character "$work/green.glb" -o "$work/green.csv" \
  --glb "$work/green_anim.glb" >/dev/null 2>&1 || fail "retarget driving the green-skinned character"
"$fxr" view --csv "$work/green.csv" --glb "$work/green_anim.glb" --video "$work/clip.mp4" -o "$work/view_green" \
  2>/dev/null || fail "fxr view of the green-skinned character"
node "$scripts/page_check.js" "file://$work/view_green/index.html?frame=10" "$work/green.png" 120 >"$work/green.json" ||
  fail "the green-skinned page: $(cat "$work/green.json")"
/usr/bin/python3 - "$work" <<'PY' || fail "the page does not draw the character's texture"
import json, sys
import cv2
import numpy as np
w = sys.argv[1]
def skin(name, state):  # mean colour (RGB) of the character's pixels, background 2b2e33 left out
    s = json.load(open(f"{w}/{state}.json"))
    assert s["errors"] == [], s["errors"]
    x, y, cw, ch = (int(round(v)) for v in s["state"]["canvas"])
    region = cv2.imread(f"{w}/{name}.png")[y:y + ch, x:x + cw, ::-1].reshape(-1, 3).astype(int)
    return region[np.abs(region - np.array([0x2b, 0x2e, 0x33])).sum(axis=1) > 40].mean(axis=0)
green, plain = skin("green", "green"), skin("f10", "f10")
print("the character's mean colour: untextured %s, green-textured %s" % (plain.round(), green.round()))
assert plain[0] > plain[1] + 15 and green[1] > green[0] + 40, (plain, green)
PY

out=$work/bad
expect_error "view without input" "give --model and --input" "$out" "$fxr" view -o "$out"
expect_error "view with both" "give --model and --input" "$out" \
  "$fxr" view --model "$model" --input "$work/clip.mp4" --csv "$work/view/anim.csv" --glb "$work/view/anim.glb" -o "$out"
printf 'file,jawOpen\na.jpg,0.5\n' > "$work/photos.csv"
expect_error "view of a photo CSV" "not a CSV of a sequence" "$out" \
  "$fxr" view --csv "$work/photos.csv" --glb "$work/view/anim.glb" -o "$out"
expect_error "view of photos" "is photos" "$out" "$fxr" view --model "$model" --input "$(dirname "$video")/photos" -o "$out"
expect_error "view of a live input" "is a live input" "$out" "$fxr" view --model "$model" --input camera:0 -o "$out"
echo "fxr view: ok"
