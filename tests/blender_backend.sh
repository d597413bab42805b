#!/usr/bin/env bash
# The headless-Blender backend through the CLI: `fxr render --backend blender`
# writes the image and its exact landmarks; `fxr datagen` with
# `render.backend: blender` makes a valid dataset (dlib finds the face on
# Blender's renders); Blender missing or crashing mid-run is one clear line
# and leaves no dataset that looks complete.
# Usage: blender_backend.sh FXR CHARACTER.glb WORKDIR CONFIGS_DIR
set -u
fxr=$1 character=$2 work=$3 configs=$4
source "$(dirname "$0")/cli_lib.sh"
command -v blender >/dev/null || fail "blender is not installed (scripts/setup.sh installs it)"
rm -rf "$work" && mkdir -p "$work"

"$fxr" render --backend blender --character "$character" --weights jawOpen=0.7,eyeBlinkLeft=1 --pose=15,5,0 \
  --size 192 -o "$work/b.png" --landmarks "$work/b.json" 2>"$work/render.log" || { cat "$work/render.log"; fail "render"; }
"$fxr" render --character "$character" --weights jawOpen=0.7,eyeBlinkLeft=1 --pose=15,5,0 \
  --size 192 -o "$work/e.png" --landmarks "$work/e.json" 2>/dev/null || fail "embree render"
/usr/bin/python3 - "$work" <<'PY' || fail "render outputs"
import json, sys
import cv2, numpy as np
w = sys.argv[1]
b, e = cv2.imread(f"{w}/b.png"), cv2.imread(f"{w}/e.png")
assert b.shape == (192, 192, 3), b.shape
lb, le = json.load(open(f"{w}/b.json")), json.load(open(f"{w}/e.json"))
assert lb["landmarks"] == le["landmarks"], "the backends project different landmarks"
# The same picture, up to Cycles' noise and shading: most pixels close.
close = (np.abs(b.astype(int) - e.astype(int)).max(axis=2) < 40).mean()
print("render --backend blender: %.1f%% of pixels within 40 levels of Embree's" % (100 * close))
assert close > 0.9, close
PY

cat > "$work/blender.yaml" <<YAML
image_size: 192
landmarks: detector
face_box: detector
identity: {sigma: 1.0, every: 6}
expression: {reasonable: $configs/reasonable.yaml}
render:
  backend: blender
  randomize: {enabled: true}
YAML
"$fxr" datagen --config "$work/blender.yaml" --character "$character" --count 12 -o "$work/b.h5" \
  2>"$work/datagen.log" || { tail -3 "$work/datagen.log"; fail "datagen with blender"; }
grep "wrote" "$work/datagen.log"
/usr/bin/python3 - "$work/b.h5" <<'PY' || fail "blender dataset"
import sys, h5py, numpy as np
f = h5py.File(sys.argv[1])
assert f["landmarks"].shape == (12, 68, 2) and f["weights"].shape == (12, 53), f["landmarks"].shape
assert f.attrs["landmark_source"] == "detector"
assert "backend: blender" in f.attrs["config"]
a, p = f["landmarks"][()], f["landmarks_projected"][()]
err = np.linalg.norm(a - p, axis=2).mean()
print("datagen with blender: 12 samples, detector vs projected %.2f px (128 frame)" % err)
assert np.isfinite(a).all() and err < 6, err
PY
"$fxr" dataset info "$work/b.h5" >/dev/null || fail "dataset info"
# Same config and seed, same bytes, whatever the worker count.
"$fxr" datagen --config "$work/blender.yaml" --character "$character" --count 12 --threads 1 -o "$work/b1.h5" \
  2>/dev/null || fail "datagen with blender, one thread"
cmp -s "$work/b.h5" "$work/b1.h5" || fail "blender datagen is not deterministic"
echo "datagen with blender: the same bytes on 1 and 2 workers"

# Bad input: Blender missing, or dying mid-run: one line, no dataset left.
printf '#!/bin/sh\necho "Segmentation fault" >&2\nkill -SEGV $$\n' > "$work/crash.sh"
chmod +x "$work/crash.sh"
sed "s|  backend: blender|  backend: blender\n  blender: {executable: $work/crash.sh}|" "$work/blender.yaml" > "$work/crash.yaml"
expect_error "blender crashes" "Blender failed (killed by signal 11): Segmentation fault" "$work/c.h5" \
  "$fxr" datagen --config "$work/crash.yaml" --character "$character" --count 12 -o "$work/c.h5"
sed "s|  backend: blender|  backend: blender\n  blender: {executable: no-blender-here}|" "$work/blender.yaml" > "$work/none.yaml"
expect_error "blender missing" "'no-blender-here' is not on PATH" "$work/n.h5" \
  "$fxr" datagen --config "$work/none.yaml" --character "$character" --count 12 -o "$work/n.h5"
printf 'backend: cycles\n' > "$work/cycles.yaml"
expect_error "bad backend" "backend: 'cycles' is not embree or blender" "$work/x.png" \
  "$fxr" render --config "$work/cycles.yaml" -o "$work/x.png"
echo "blender_backend: ok"
