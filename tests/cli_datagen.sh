#!/usr/bin/env bash
# fxr datagen end to end: a real kill -9 and --resume give the same bytes as an
# uninterrupted run; the file reads in h5py with the documented names and
# shapes; dataset info/show work; bad input is one clear line.
# Usage: cli_datagen.sh FXR CHARACTER.glb WORKDIR CONFIGS_DIR
set -u
fxr=$1 character=$2 work=$3 configs=$4
rm -rf "$work" && mkdir -p "$work"
source "$(dirname "$0")/cli_lib.sh"

fast_datagen_config "$work/fast.yaml" 10

# Reference run, then the same run killed mid-way and resumed.
"$fxr" datagen --config "$work/fast.yaml" --character "$character" --count 4000 --seed 5 -o "$work/ref.h5" 2>/dev/null \
  || fail "reference run"
"$fxr" datagen --config "$work/fast.yaml" --character "$character" --count 4000 --seed 5 -o "$work/cut.h5" 2>/dev/null &
pid=$!
for _ in $(seq 1 400); do
  [ "$(ls "$work/cut.h5.parts" 2>/dev/null | grep -c block)" -ge 20 ] && break
  sleep 0.01
done
kill -9 $pid 2>/dev/null; wait $pid 2>/dev/null
[ -e "$work/cut.h5" ] && fail "a killed run left a complete-looking cut.h5"
parts=$(ls "$work/cut.h5.parts" 2>/dev/null | grep -c block)
[ "$parts" -ge 1 ] && [ "$parts" -lt 400 ] || fail "expected a partial run, found $parts of 400 blocks"
"$fxr" datagen --config "$work/fast.yaml" --character "$character" --count 4000 --seed 5 -o "$work/cut.h5" --resume 2>"$work/resume.log" \
  || { cat "$work/resume.log"; fail "resume"; }
grep -q "resumed" "$work/resume.log" || fail "resume did not report resumed samples"
cmp -s "$work/ref.h5" "$work/cut.h5" || fail "kill + resume differs from the uninterrupted run"
echo "ok: killed after $parts/400 blocks, resumed to the same bytes"

# h5py reads the documented layout.
/usr/bin/python3 - "$work/ref.h5" <<'PY' || fail "h5py check"
import sys, h5py, numpy as np
f = h5py.File(sys.argv[1], "r")
n = 4000
want = {"landmarks": (n, 68, 2), "landmarks_projected": (n, 68, 2), "image_landmarks": (n, 68, 2),
        "image_landmarks_projected": (n, 68, 2), "visible": (n, 68), "weights": (n, 53), "pose": (n, 3),
        "face_box": (n, 4), "attempts": (n,), "identity": (n,), "template": (68, 2)}
for name, shape in want.items():
    assert f[name].shape == shape, (name, f[name].shape)
assert f["landmarks"].dtype == np.float32 and f["weights"].dtype == np.float32 and f["visible"].dtype == np.uint8
names = [s.decode() if isinstance(s, bytes) else s for s in f.attrs["blendshape_names"]]
assert len(names) == 53 and names[0] == "browDownLeft" and "jawOpen" in names, names[:3]
a = f.attrs
src = a["landmark_source"]
assert (src.decode() if isinstance(src, bytes) else src) == "projected"
assert int(a["seed"]) == 5 and int(a["format_version"]) == 1 and int(a["total_count"]) == n
assert float(a["identity_sigma"]) == 1.0
w = f["weights"][:]
assert (w >= 0).all() and (w <= 1).all() and ((w > 0).sum(1) <= 5).all()
lm = f["landmarks"][:]
assert lm.min() > -20 and lm.max() < 148, (lm.min(), lm.max())
print("ok: h5py reads", len(want), "datasets; weights in [0,1], <= 5 active")
PY

"$fxr" dataset info "$work/ref.h5" > "$work/info.txt" || fail "dataset info"
grep -q "4000 samples" "$work/info.txt" || fail "info lacks the count"
grep -q "activation rate per blendshape" "$work/info.txt" || fail "info lacks activation rates"
"$fxr" dataset show "$work/ref.h5" --character "$character" --index 0 3999 -o "$work/show.png" 2>"$work/show.log" \
  || { cat "$work/show.log"; fail "dataset show"; }
[ -s "$work/show.png" ] || fail "show wrote nothing"
grep -q "regenerates" "$work/show.log" && fail "dataset show regenerated other samples than the file holds"
"$fxr" dataset show "$work/ref.h5" --character "$character" --index 4000 -o "$work/show2.png" 2>/dev/null \
  && fail "dataset show accepted an index past the end"
echo "ok: dataset info and show"

# --save-images keeps every render, named by sample index.
mkdir -p "$work/images"
printf "image_size: 128\nidentity: {every: 10}\nexpression: {reasonable: $configs/reasonable.yaml}\n" > "$work/det.yaml"
"$fxr" datagen --config "$work/det.yaml" --character "$character" --count 12 -o "$work/img.h5" --save-images "$work/images" \
  2>/dev/null || fail "datagen --save-images"
[ "$(ls "$work/images" | grep -c '^sample_.*\.png$')" -eq 12 ] || fail "expected 12 saved renders, got $(ls "$work/images")"
[ -f "$work/images/sample_0000011.png" ] || fail "renders are not named by sample index"
echo "ok: --save-images wrote 12 renders"

# Bad input: one line, non-zero exit, nothing left behind.
printf 'count: 10\npose:\n  yaw: {sigma: 5, limt: 3}\n' > "$work/typo.yaml"
printf 'expression:\n  max_active: 0\n  count_weights: []\n' > "$work/zero.yaml"
printf 'exclusive_pairs:\n  - [jawOpen, jawOpn]\n' > "$work/badr.yaml"
printf "expression: {reasonable: $work/badr.yaml}\n" > "$work/badref.yaml"
o=$work/bad.h5
expect_error "unknown config key" "unknown key 'limt' (line 3)" "$o" "$fxr" datagen --config "$work/typo.yaml" --character "$character" -o "$o"
expect_error "max_active 0" "max_active must be >= 1" "$o" "$fxr" datagen --config "$work/zero.yaml" --character "$character" -o "$o"
expect_error "unknown name in the Reasonable Array" "'jawOpn' is not a blendshape" "$o" "$fxr" datagen --config "$work/badref.yaml" --character "$character" -o "$o"
expect_error "unwritable output" "does not exist" "" "$fxr" datagen --config "$work/fast.yaml" --character "$character" -o /nonexistent-dir/ds.h5
expect_error "bad shard" "--shard" "$o" "$fxr" datagen --config "$work/fast.yaml" --character "$character" -o "$o" --shard 3/2
expect_error "bad landmarks mode" "--landmarks" "$o" "$fxr" datagen --config "$work/fast.yaml" --character "$character" -o "$o" --landmarks mesh
mkdir -p "$o.parts" && printf 'junk' > "$o.parts/block-00000000.bin"
expect_error "corrupt part file on --resume" "corrupt part file" "$o" "$fxr" datagen --config "$work/fast.yaml" --character "$character" -o "$o" --count 40 --resume
[ -e "$o.parts/block-00000000.bin" ] || fail "the corrupt part was deleted behind the user's back"
rm -rf "$o.parts"
printf 'not hdf5' > "$work/junk.h5"
expect_error "dataset info on a non-dataset" "not an HDF5 file" "" "$fxr" dataset info "$work/junk.h5"
# The seal: a dataset edited in place by h5py is refused until rehashed, then
# read with the edit.
cp "$work/ref.h5" "$work/edited.h5"
/usr/bin/python3 -c 'import h5py, sys; f = h5py.File(sys.argv[1], "r+"); f["weights"][0, 0] = 0.5; f.close()' \
  "$work/edited.h5" || fail "h5py edit"
expect_error "dataset edited in place" "differ from the checksum in its fxr seal" "" "$fxr" dataset info "$work/edited.h5"
"$fxr" dataset rehash "$work/edited.h5" 2>/dev/null || fail "dataset rehash"
"$fxr" dataset info "$work/edited.h5" >/dev/null || fail "rehashed dataset refused"
/usr/bin/python3 -c 'import h5py, sys; assert h5py.File(sys.argv[1], "r")["weights"][0, 0] == 0.5' "$work/edited.h5" \
  || fail "rehash lost the edit"
cp "$work/ref.h5" "$work/same.h5" && "$fxr" dataset rehash "$work/same.h5" 2>/dev/null && cmp -s "$work/ref.h5" "$work/same.h5" \
  || fail "rehash of an unedited dataset changed its bytes"
echo "ok: an edited dataset is refused until fxr dataset rehash"
echo "datagen cli ok"

# fxr poses estimate: renders at known poses come back within a few degrees, and
# the CSV works as a datagen pose bank.
mkdir -p "$work/poses" "$work/blank"
for p in -30,0,0 -15,5,0 0,0,0 10,-10,5 20,8,-5 30,0,0; do
  "$fxr" render --character "$character" --pose="$p" --size 256 -o "$work/poses/p_$p.png" 2>/dev/null || fail "render $p"
done
# The render camera: 256 px over a 16 deg vertical field of view.
focal=$(/usr/bin/python3 -c "import math; print(128 / math.tan(math.radians(8)))")
"$fxr" poses estimate --character "$character" --input "$work/poses" -o "$work/poses.csv" --focal "$focal" 2>/dev/null \
  || fail "poses estimate"
/usr/bin/python3 - "$work/poses.csv" <<'PY' || fail "estimated poses"
import sys
rows = [list(map(float, l.split(","))) for l in open(sys.argv[1]).read().split("\n")[1:] if l]
# Folder order: p_-15, p_-30, p_0, p_10, p_20, p_30 (sorted by name).
want = [(-15, 5, 0), (-30, 0, 0), (0, 0, 0), (10, -10, 5), (20, 8, -5), (30, 0, 0)]
assert len(rows) == 6, rows
worst = max(abs(a - b) for r, w in zip(rows, want) for a, b in zip(r, w))
assert worst < 4.0, (worst, rows)
print("ok: poses estimate within %.1f deg of the rendered poses" % worst)
PY
cat > "$work/bank.yaml" <<YAML
image_size: 128
landmarks: projected
face_box: projected
pose: {source: bank, bank: $work/poses.csv}
expression: {reasonable: $configs/reasonable.yaml}
YAML
"$fxr" datagen --config "$work/bank.yaml" --character "$character" --count 50 -o "$work/bank.h5" 2>/dev/null || fail "datagen with a pose bank"
"$fxr" dataset info "$work/bank.h5" | grep -q "pose_bank_size=6" || fail "bank size not recorded"
"$fxr" render --character "$character" --size 64 --pose=0,0,0 -o "$work/blank/tiny.png" 2>/dev/null  # face too small to detect
expect_error "no face in any frame" "no face found in any of 1 frames" "$work/none.csv" \
  "$fxr" poses estimate --character "$character" --input "$work/blank" -o "$work/none.csv"
echo "poses ok"
