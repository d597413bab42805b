#!/usr/bin/env bash
# ONNX export end to end: every variant (and the paper's recipe) exported, checked, and run by OpenCV
# dnn (fxr predict) and by onnxruntime (npm onnxruntime-node), each equal to
# libtorch within 1e-5 at batch 1 and 1,000 on 1,000 samples; the
# post-processing graph equals the C++ post-processing exactly; bad input.
# Usage: cli_onnx.sh FXR CHARACTER.glb WORKDIR CONFIGS_DIR SCRIPTS_DIR NODE_DIR
set -u
fxr=$1 character=$2 work=$3 configs=$4 scripts=$5 node_dir=$6
rm -rf "$work" && mkdir -p "$work"
source "$(dirname "$0")/cli_lib.sh"
[ -f "$node_dir/node_modules/onnxruntime-node/package.json" ] || fail "onnxruntime-node missing: run scripts/fetch_onnxruntime.sh"
ort() { NODE_PATH="$node_dir/node_modules" node "$scripts/onnxruntime_predict.js" "$@"; }

cat > "$work/fast.yaml" <<YAML
image_size: 128
landmarks: projected
face_box: projected
expression: {reasonable: $configs/reasonable.yaml}
YAML
"$fxr" datagen --config "$work/fast.yaml" --character "$character" --count 1500 --seed 7 -o "$work/d.h5" 2>/dev/null || fail "datagen"
"$fxr" datagen --config "$work/fast.yaml" --character "$character" --count 1000 --seed 9 -o "$work/test.h5" 2>/dev/null || fail "datagen test"
printf 'regions: %s/regions.yaml\nlr: 1.0e-3\n' "$configs" > "$work/train.yaml"
/usr/bin/python3 -c "
import h5py, numpy as np, sys
h5py.File(sys.argv[1])['landmarks'][()].astype('<f4').tofile(sys.argv[2])" "$work/test.h5" "$work/x.f32" || fail "input file"

# Every variant of fxr's recipe (standardised input, context, mirror-symmetric,
# clamped linear output), and the paper's (sigmoid, no context, one view).
sed "s|^regions: regions.yaml|regions: $configs/regions.yaml|" "$configs/train_paper.yaml" > "$work/paper.yaml"
for v in none conv full paper; do
  if [ "$v" = paper ]; then args=(--config "$work/paper.yaml" --variant full); else args=(--config "$work/train.yaml" --variant "$v"); fi
  "$fxr" train --data "$work/d.h5" "${args[@]}" --epochs 1 --out "$work/$v" \
    --character "$character" >/dev/null 2>&1 || fail "train $v"
  "$fxr" export-onnx --model "$work/$v" -o "$work/$v.onnx" 2>/dev/null || fail "export $v"
  for key in blendshape_names alignment_template dataset_hash variant output fxr_version jawOpen; do
    grep -qa "$key" "$work/$v.onnx" || fail "$v.onnx lacks metadata $key"
  done
  "$fxr" predict --model "$work/$v" --data "$work/test.h5" -o "$work/$v.torch.h5" >/dev/null 2>&1 || fail "predict libtorch $v"
  for b in 1 1000; do
    "$fxr" predict --model "$work/$v.onnx" --batch "$b" --data "$work/test.h5" -o "$work/$v.cv$b.h5" >/dev/null 2>&1 \
      || fail "predict opencv $v batch $b"
    ort "$work/$v.onnx" "$work/x.f32" "$work/$v.ort$b.f32" "$b" || fail "onnxruntime $v batch $b"
  done
  /usr/bin/python3 - "$work" "$v" <<'PY' || fail "$v: runtimes differ"
import sys, h5py, numpy as np
w, v = sys.argv[1:]
ref = h5py.File(f"{w}/{v}.torch.h5")["weights"][()]
assert ref.shape == (1000, 53)
for b in (1, 1000):
    cv = h5py.File(f"{w}/{v}.cv{b}.h5")["weights"][()]
    ort = np.fromfile(f"{w}/{v}.ort{b}.f32", "<f4").reshape(1000, 53)
    dc, do = np.abs(cv - ref).max(), np.abs(ort - ref).max()
    print(f"ok: {v} batch {b}: max |libtorch - opencv| {dc:.2e}, max |libtorch - onnxruntime| {do:.2e}")
    assert dc < 1e-5 and do < 1e-5
PY
done

# Post-processing in the graph: OpenCV runs it equal to the C++ zeroing of its
# own raw output; onnxruntime within 1e-5. The paper's sigmoid outputs are
# all > 0 (every forbidden pair is active in every sample); fxr's clamped
# linear ones are often exactly 0.
for v in full paper; do
  "$fxr" export-onnx --model "$work/$v" -o "$work/post.onnx" --with-postprocess --reasonable "$configs/reasonable.yaml" \
    2>/dev/null || fail "export $v with post-processing"
  "$fxr" predict --model "$work/post.onnx" --data "$work/test.h5" -o "$work/post.cv.h5" >/dev/null 2>&1 || fail "predict post"
  "$fxr" predict --model "$work/$v.onnx" --postprocess --reasonable "$configs/reasonable.yaml" --data "$work/test.h5" \
    -o "$work/post.cpp.h5" >/dev/null 2>&1 || fail "predict --postprocess"
  ort "$work/post.onnx" "$work/x.f32" "$work/post.ort.f32" 1000 || fail "onnxruntime post"
  /usr/bin/python3 - "$work" "$v" <<'PY' || fail "$v: post-processing differs"
import sys, h5py, numpy as np
w, v = sys.argv[1:]
cv = h5py.File(f"{w}/post.cv.h5")["weights"][()]
cpp = h5py.File(f"{w}/post.cpp.h5")["weights"][()]
raw = h5py.File(f"{w}/{v}.cv1000.h5")["weights"][()]
ort = np.fromfile(f"{w}/post.ort.f32", "<f4").reshape(cv.shape)
zeroed = int((cpp == 0).sum() - (raw == 0).sum())
assert zeroed > 100, zeroed
assert v != "paper" or (raw > 0).all()
assert np.array_equal(cv, cpp), np.abs(cv - cpp).max()
assert np.abs(ort - cpp).max() < 1e-5
print(f"ok: {v}: post-processing graph == C++ exactly ({zeroed} weights zeroed), onnxruntime within {np.abs(ort - cpp).max():.1e}")
PY
done

# Bad input: one line, non-zero exit, no .onnx left behind.
o="$work/bad.onnx"
expect_error "no checkpoint" "no such run directory" "$o" "$fxr" export-onnx --model "$work/nothing" -o "$o"
cp -r "$work/full" "$work/odd" && sed -i 's/"variant": "full"/"variant": "grand"/' "$work/odd/model.json"
expect_error "unknown variant" "unknown network variant 'grand'" "$o" "$fxr" export-onnx --model "$work/odd" -o "$o"
expect_error "unwritable output" "$work/no/dir" "" "$fxr" export-onnx --model "$work/full" -o "$work/no/dir/x.onnx"
expect_error "opset too old" "--opset: a whole number in [11, 17], got 9" "$o" "$fxr" export-onnx --model "$work/full" -o "$o" --opset 9
printf 'not onnx' > "$work/junk.onnx"
expect_error "corrupt .onnx" "not an ONNX model" "$work/p.h5" "$fxr" predict --model "$work/junk.onnx" --data "$work/test.h5" -o "$work/p.h5"
"$fxr" export-onnx --model "$work/full" -o "$work/opset11.onnx" --opset 11 2>/dev/null || fail "opset 11"
echo "PASS"
