#!/usr/bin/env bash
# The image modules end to end on the model cli_retarget.sh trained (a copy):
# datagen's crops, fxr train-module for puff, sneer, lip and eyes (deterministic
# by seed), the module files run by OpenCV dnn and onnxruntime alike, retarget
# reading cheekPuff / noseSneer / mouthUpperUp from them on real footage (--puff /
# --sneer / --lip module, and auto when the folder has them; blink and gaze from the eyes
# module, --eyes / --blink / --gaze), and bad input: a folder without
# a module, a module of another character, a dataset without crops.
# Usage: cli_modules.sh FXR CHARACTER.glb MODEL VIDEO WORKDIR CONFIGS_DIR SCRIPTS_DIR NODE_DIR
set -u
fxr=$1 character=$2 model=$3 video=$4 work=$5 configs=$6 scripts=$7 node_dir=$8
source "$(dirname "$0")/cli_lib.sh"
[ -f "$node_dir/node_modules/onnxruntime-node/package.json" ] || fail "onnxruntime-node missing: run scripts/fetch_onnxruntime.sh"
rm -rf "$work" && mkdir -p "$work"
cp -r "$model" "$work/run"
rm -f "$work/run"/module_*

# 300 renders with detector points and crops (~8 s).
"$fxr" datagen --config "$configs/modules.yaml" --character "$character" --count 300 --seed 5 -o "$work/crops.h5" \
  >/dev/null 2>"$work/datagen.log" || { tail -3 "$work/datagen.log"; fail "datagen --crops"; }
"$fxr" dataset info "$work/crops.h5" | grep -q "^crops: cheek_right cheek_left nose (64 x 64 grey" || fail "dataset info names the crops"
"$fxr" datagen --config "$configs/datagen.yaml" --character "$character" --count 20 --crops nose --landmarks projected \
  -o "$work/bad.h5" 2>&1 | grep -q "need landmarks: detector" || fail "crops refused without detector points"

# The sneer of train-module's default three members, the others of one.
declare -A members=([puff]="--members 1" [sneer]="" [lip]="--members 1")
for m in puff sneer lip; do
  # shellcheck disable=SC2086
  "$fxr" train-module --data "$work/crops.h5" --module "$m" --model "$work/run" --epochs 2 ${members[$m]} \
    >"$work/$m.out" 2>&1 || { cat "$work/$m.out"; fail "train-module $m"; }
  for f in onnx json png; do [ -s "$work/run/module_$m.$f" ] || fail "no module_$m.$f"; done
  grep "R2 through the exported file" "$work/$m.out" || fail "$m: no test figures"
done
grep -q "member 3 alone: noseSneerLeft" "$work/sneer.out" || fail "sneer: no figures for each member"
/usr/bin/python3 - "$work/run" <<'PY' || fail "the members' report"
import sys, json
d = json.load(open(f"{sys.argv[1]}/module_sneer.json"))
assert d["members"] == 3 and len(d["best_epochs"]) == 3 and len(d["member_test_r2"]) == 3, d
# The metadata entry members = "3" as protobuf writes it (key: field 1, value: field 2).
assert b"\x0a\x07members\x12\x013" in open(f"{sys.argv[1]}/module_sneer.onnx", "rb").read()
one = json.load(open(f"{sys.argv[1]}/module_puff.json"))
assert one["members"] == 1 and len(one["best_epochs"]) == 1 and one["member_test_r2"] == [], one
print(f"ok: sneer module of 3 members (best epochs {d['best_epochs']}), the puff of one")
PY
mkdir -p "$work/again"
cp "$work/run/model.json" "$work/run/best.pt" "$work/again/"
"$fxr" train-module --data "$work/crops.h5" --module sneer --model "$work/again" --epochs 2 >/dev/null 2>&1 ||
  fail "train-module again"
cmp -s "$work/run/module_sneer.onnx" "$work/again/module_sneer.onnx" || fail "same seed, different module bytes"
[ ! -e "$work/run/module_sneer.onnx.member" ] || fail "a member's file left behind"
echo "ok: the same seed gives the same module file"

# OpenCV dnn (python3-opencv, the runtime fxr links) and onnxruntime on the
# dataset's crops, standardised as face::standardise_crop does.
/usr/bin/python3 - "$work" <<'PY' || fail "crops file"
import sys, h5py, numpy as np
w = sys.argv[1]
f = h5py.File(f"{w}/crops.h5")
# configs/modules.yaml's draw: 45% of the samples come from its nine sets
# (5% each): both cheeks puffed, three smiles (both corners with both cheeks or both
# upper-lip raisers), three the lips pressed (alone, with the chin raised,
# with the lips rolled), one the chin raised with the lips rolled; most of the
# rest start from a puff or a sneer (30k samples: smiles 0.15, pressed 0.15, chin
# and rolls 0.05, both puffed 0.06, a puff or a sneer 0.42).
names = list(f.attrs["blendshape_names"])
on = f["weights"][()] > 0
both = lambda a: on[:, names.index(a + "Left")] & on[:, names.index(a + "Right")]
smile_set = both("mouthSmile") & (both("cheekSquint") | both("mouthUpperUp"))
pressed = both("mouthPress")
chin_rolled = on[:, [names.index(n) for n in ("mouthShrugLower", "mouthRollLower", "mouthRollUpper")]].all(1)
boosted = on[:, [names.index(n) for n in ("cheekPuffLeft", "cheekPuffRight", "noseSneerLeft", "noseSneerRight")]].any(1)
puffed = both("cheekPuff")
print(f"ok: crops set: {smile_set.mean():.2f} smile sets, {pressed.mean():.2f} pressed lips, "
      f"{chin_rolled.mean():.2f} chin raised with the lips rolled, {puffed.mean():.2f} both cheeks puffed, "
      f"{boosted.mean():.2f} with a puff or a sneer")
assert 0.08 < smile_set.mean() < 0.25 and 0.08 < pressed.mean() < 0.25 and 0.01 < chin_rolled.mean() < 0.1 \
    and 0.02 < puffed.mean() < 0.12 and boosted.mean() > 0.3, \
    (smile_set.mean(), pressed.mean(), chin_rolled.mean(), puffed.mean(), boosted.mean())
c = f["crops"][:, 2].astype(np.float64)  # nose
m = c.mean(axis=(1, 2), keepdims=True)
s = np.maximum(1.0, c.std(axis=(1, 2), keepdims=True))
((c - m) / s).astype("<f4")[:, None].tofile(f"{w}/nose.f32")
PY
FXR_ORT_DIMS=1,64,64 NODE_PATH="$node_dir/node_modules" node "$scripts/onnxruntime_predict.js" \
  "$work/run/module_sneer.onnx" "$work/nose.f32" "$work/nose.ort.f32" 64 || fail "onnxruntime"
/usr/bin/python3 - "$work" <<'PY' || fail "runtimes differ"
import sys, numpy as np, cv2
w = sys.argv[1]
x = np.fromfile(f"{w}/nose.f32", "<f4").reshape(-1, 1, 64, 64)
net = cv2.dnn.readNetFromONNX(f"{w}/run/module_sneer.onnx")
net.setInput(x)
cv = net.forward().reshape(-1, 2)
ort = np.fromfile(f"{w}/nose.ort.f32", "<f4").reshape(-1, 2)
d = np.abs(cv - ort).max()
print(f"ok: sneer module on {len(x)} crops: max |opencv - onnxruntime| {d:.1e}, outputs in [{cv.min():.3f}, {cv.max():.3f}]")
assert d < 1e-5 and cv.min() > 0 and cv.max() < 1
PY

# Retarget reads the modules' targets from their crops; the rest is the
# network's (the plain network's: the refinement holds the modules' readings,
# so its fit of the other shapes moves with them). With nothing taken off or
# post-processed, refined or not, the modules' columns are their own.
run=("$fxr" retarget --model "$work/run" --character "$character" --reasonable "$configs/reasonable.yaml" --input "$video")
modules=(--puff module --sneer module --lip module)
"${run[@]}" -o "$work/m.csv" "${modules[@]}" --refine none 2>"$work/m.log" || { cat "$work/m.log"; fail "retarget --puff module"; }
"${run[@]}" -o "$work/n.csv" --puff network --sneer network --lip network --refine none 2>/dev/null || fail "retarget --puff network"
"${run[@]}" -o "$work/mm.csv" "${modules[@]}" 2>/dev/null || fail "retarget --puff module --refine map"
"${run[@]}" -o "$work/auto.csv" 2>/dev/null || fail "retarget (auto)"
cmp -s "$work/mm.csv" "$work/auto.csv" || fail "auto does not use the folder's modules"
"${run[@]}" -o "$work/mh.csv" "${modules[@]}" --no-rest-offset --no-post 2>/dev/null || fail "retarget --no-rest-offset"
"${run[@]}" -o "$work/mp.csv" "${modules[@]}" --refine none --no-post 2>/dev/null || fail "retarget --refine none --no-post"
/usr/bin/python3 - "$work" <<'PY' || fail "module columns"
import sys, csv, numpy as np
w = sys.argv[1]
def read(f):
    rows = list(csv.DictReader(open(f"{w}/{f}")))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0] if k not in ("frame", "time", "found")}
m, n, h, p = read("m.csv"), read("n.csv"), read("mh.csv"), read("mp.csv")
mods = ["cheekPuffLeft", "cheekPuffRight", "noseSneerLeft", "noseSneerRight", "mouthUpperUpLeft", "mouthUpperUpRight"]
for k in mods:
    assert np.abs(m[k] - n[k]).max() > 1e-3, f"{k}: the module changed nothing"
    assert 0 <= m[k].min() and m[k].max() <= 1, k
same = [k for k in m if k not in mods and np.abs(m[k] - n[k]).max() < 1e-6]
print(f"ok: retarget: the modules' {len(mods)} columns differ from the network's (cheekPuffLeft mean "
      f"{m['cheekPuffLeft'].mean():.3f} vs {n['cheekPuffLeft'].mean():.3f}), {len(same)} of {len(m) - len(mods)} other "
      "columns identical")
assert len(same) >= 0.8 * (len(m) - len(mods))
d = max(np.abs(h[k] - p[k]).max() for k in mods)
moved = [k for k in h if k not in mods and np.abs(h[k] - p[k]).max() > 1e-3]
print(f"ok: refined, the modules' columns are theirs (max difference {d:.1e}); the fit moved {len(moved)} others")
assert d < 1.5e-4 and moved, (d, moved)  # the CSV's 4 decimals: one unit off at a rounding edge
PY

# A photo has no rest frames: the lip module (a moustache reads as a raised
# lip) is left out there, the others read it.
/usr/bin/python3 -c "import cv2, sys; ok, im = cv2.VideoCapture(sys.argv[1]).read(); assert ok and cv2.imwrite(sys.argv[2], im)" \
  "$video" "$work/face.png" || fail "a photo from the video"
photo=("$fxr" retarget --model "$work/run" --character "$character" --reasonable "$configs/reasonable.yaml" --input "$work/face.png")
"${photo[@]}" -o "$work/pm.csv" "${modules[@]}" 2>"$work/pm.log" || fail "retarget a photo with the modules"
grep -q "lip module: read in videos only" "$work/pm.log" || fail "a photo with --lip module: no warning"
"${photo[@]}" -o "$work/pn.csv" --puff network --sneer network --lip network 2>/dev/null || fail "retarget a photo, no modules"
# The refinement holds the modules' targets: mouthUpperUp stays the
# network's (the plain network's reading of it), refined photo or not.
"${photo[@]}" -o "$work/pr.csv" "${modules[@]}" --refine none 2>/dev/null || fail "retarget a photo, --refine none"
/usr/bin/python3 - "$work" <<'PY' || fail "photo columns"
import sys, csv
w = sys.argv[1]
m, n, r = (next(csv.DictReader(open(f"{w}/{f}"))) for f in ("pm.csv", "pn.csv", "pr.csv"))
for k in ("mouthUpperUpLeft", "mouthUpperUpRight"):
    assert m[k] == r[k], f"{k}: the lip module was read in a photo, or the refinement moved its target"
assert any(abs(float(m[k]) - float(n[k])) > 1e-3 for k in ("cheekPuffLeft", "cheekPuffRight", "noseSneerLeft", "noseSneerRight")), \
    "puff and sneer modules not read in a photo"
print("ok: a photo: mouthUpperUp the network's, puff and sneer the modules'")
PY

# Bad input: the fixture's folder has no modules; a module of another character.
expect_error "--puff module without one" "or pass --puff network" "$work/x.csv" \
  "$fxr" retarget --model "$model" --character "$character" --input "$video" --puff module -o "$work/x.csv"
mkdir -p "$work/other"
cp "$work/run/model.json" "$work/run/best.pt" "$work/run/conventions.json" "$work/other/" 2>/dev/null
/usr/bin/python3 - "$work" <<'PY' || fail "forge"
import sys
w = sys.argv[1]
b = open(f"{w}/run/module_puff.onnx", "rb").read()
key = b.index(b"character")  # the metadata value follows its key: change its first letter
i = key + len(b"character") + 2
open(f"{w}/other/module_puff.onnx", "wb").write(b[:i] + bytes([b[i] ^ 1]) + b[i + 1:])
PY
expect_error "a module of another character" "was trained on character" "$work/x.csv" \
  "$fxr" retarget --model "$work/other" --character "$character" --input "$video" -o "$work/x.csv"
printf 'regions: %s/regions.yaml\n' "$configs" > /dev/null
"$fxr" datagen --config "$configs/datagen.yaml" --character "$character" --count 50 --landmarks projected \
  -o "$work/plain.h5" >/dev/null 2>&1 || fail "datagen plain"
# The eyes module: crops of both eyes, blink and gaze read from them
# (--eyes module) instead of the lids and the iris (--eyes geometric).
expect_error "--eyes module without one" "or pass --eyes geometric" "$work/x.csv" \
  "$fxr" retarget --model "$model" --character "$character" --input "$video" --eyes module -o "$work/x.csv"
"$fxr" datagen --config "$configs/eyes.yaml" --character "$character" --count 200 --seed 5 -o "$work/eyes.h5" \
  >/dev/null 2>"$work/datagen.log" || { tail -3 "$work/datagen.log"; fail "datagen eyes"; }
"$fxr" train-module --data "$work/eyes.h5" --module eyes --model "$work/run" --epochs 2 --members 1 >"$work/eyes.out" 2>&1 ||
  { cat "$work/eyes.out"; fail "train-module eyes"; }
grep -q "eyeBlinkLeft" "$work/eyes.out" || fail "eyes: no test figures"
"${run[@]}" -o "$work/em.csv" --eyes module 2>"$work/em.log" || { cat "$work/em.log"; fail "retarget --eyes module"; }
grep -q "eyes module: $work/run/module_eyes.onnx" "$work/em.log" || fail "the log names the eyes module"
"${run[@]}" -o "$work/eg.csv" --eyes geometric 2>/dev/null || fail "retarget --eyes geometric"
"${run[@]}" -o "$work/en.csv" --eyes network 2>/dev/null || fail "retarget --eyes network"
"${run[@]}" -o "$work/ebn.csv" --blink module --gaze network 2>/dev/null || fail "retarget --blink module --gaze network"
/usr/bin/python3 - "$work" <<'PY' || fail "eye columns"
import sys, csv, numpy as np
w = sys.argv[1]
def read(f):
    rows = list(csv.DictReader(open(f"{w}/{f}")))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0] if k not in ("frame", "time", "found")}
m, g, n, bn = read("em.csv"), read("eg.csv"), read("en.csv"), read("ebn.csv")
blinks = ["eyeBlinkLeft", "eyeBlinkRight"]
looks = [f"eyeLook{d}{s}" for d in ("In", "Out", "Up", "Down") for s in ("Left", "Right")]
for k in blinks + looks:
    assert 0 <= m[k].min() and m[k].max() <= 1, k
for k in blinks:
    assert np.abs(m[k] - g[k]).max() > 1e-3, f"{k}: the module changed nothing"
    assert np.abs(bn[k] - m[k]).max() < 1e-6, f"{k}: --blink module is not the module's blink"
assert max(np.abs(m[k] - g[k]).max() for k in looks) > 1e-3, "the module's gaze is the geometric one"
assert max(np.abs(n[k] - g[k]).max() for k in looks) > 1e-3, "the network's gaze is the geometric one"
for k in looks:
    assert np.abs(bn[k] - n[k]).max() < 1e-6, f"{k}: --gaze network is not the network's gaze"
print(f"ok: --eyes module: blink and gaze from the crops (eyeBlinkLeft mean {m['eyeBlinkLeft'].mean():.3f} vs "
      f"geometric {g['eyeBlinkLeft'].mean():.3f}); --blink module --gaze network takes each from its own")
PY

expect_error "train-module on a dataset without crops" "no cheek_right crops" "" \
  "$fxr" train-module --data "$work/plain.h5" --module puff --model "$work/run"
expect_error "an unknown module" "not one of puff, sneer, lip, eyes" "" \
  "$fxr" train-module --data "$work/crops.h5" --module ears --model "$work/run"
expect_error "no members" "--members: a whole number in [1, 16], got 0" "" \
  "$fxr" train-module --data "$work/crops.h5" --module sneer --model "$work/run" --members 0
echo "PASS"
