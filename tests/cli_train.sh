#!/usr/bin/env bash
# fxr train / predict / ablate end to end on a small real dataset: the run
# directory's files, predictions readable in h5py, the ablation tables, and
# bad input as one clear line.
# Usage: cli_train.sh FXR CHARACTER.glb WORKDIR CONFIGS_DIR
# Also: the detector conventions (fxr conventions fit) and a mapped run.
set -u
fxr=$1 character=$2 work=$3 configs=$4
scripts=$(cd "$(dirname "$0")/../scripts" && pwd)
rm -rf "$work" && mkdir -p "$work"
source "$(dirname "$0")/cli_lib.sh"

fast_datagen_config "$work/fast.yaml"
"$fxr" datagen --config "$work/fast.yaml" --character "$character" --count 1500 --seed 7 -o "$work/d.h5" 2>/dev/null \
  || fail "datagen"
"$fxr" datagen --config "$work/fast.yaml" --character "$character" --count 300 --seed 8 -o "$work/unseen.h5" 2>/dev/null \
  || fail "datagen unseen"
printf 'regions: %s/regions.yaml\nlr: 1.0e-3\n' "$configs" > "$work/train.yaml"

"$fxr" train --data "$work/d.h5" --config "$work/train.yaml" --out "$work/full" --epochs 2 --character "$character" \
  >"$work/train.out" 2>"$work/train.log" || { cat "$work/train.log"; fail "train"; }
grep -q "full epoch 2/2: loss" "$work/train.log" || fail "no per-epoch log line"
grep -q "landmark reprojection" "$work/train.out" || fail "no test summary"
for f in model.json split.json best.pt last.pt log.csv curves.png metrics.json per_target.csv; do
  [ -s "$work/full/$f" ] || fail "run directory lacks $f"
done
/usr/bin/python3 - "$work" <<'PY' || fail "run directory contents"
import sys, json, csv
w = sys.argv[1]
m = json.load(open(f"{w}/full/model.json"))
assert m["variant"] == "full" and m["epochs_done"] == 2 and len(m["log"]) == 2, m["epochs_done"]
assert len(m["blendshape_names"]) == 53 and len(m["alignment"]["points"]) == 68
s = json.load(open(f"{w}/full/split.json"))
n = len(s["train"]) + len(s["val"]) + len(s["test"])
assert n == 1500 and not set(s["train"]) & set(s["test"]), n
rows = list(csv.DictReader(open(f"{w}/full/log.csv")))
assert [r["epoch"] for r in rows] == ["1", "2"] and float(rows[1]["loss"]) < float(rows[0]["loss"]), rows
met = json.load(open(f"{w}/full/metrics.json"))
assert met["samples"] == len(s["test"]) and 0 < met["mse_all"] < 0.2 and met["reprojection_px2"] > 0, met
assert len(met["per_target_mse"]) == 53 and len(met["reprojection_per_region_px2"]) == 8
r2 = [v for v in met["per_target_r2"].values() if v is not None]
assert len(r2) > 40 and met["learned_targets"] == sum(v > 0.5 for v in r2), met["learned_targets"]
assert -1 < met["median_r2"] < 1, met["median_r2"]
pt = list(csv.DictReader(open(f"{w}/full/per_target.csv")))
assert len(pt) == 53 and abs(float(pt[26]["test_r2"]) - met["per_target_r2"][pt[26]["target"]]) < 1e-3, pt[26]
# The input standardisation is the training split's, recorded for users.
assert len(m["input"]["mean"]) == 136 and min(m["input"]["std"]) > 0 and m["output"] == "linear", m["input"]["normalisation"]
assert open(f"{w}/full/curves.png", "rb").read(8) == b"\x89PNG\r\n\x1a\n"
print("ok: run directory", met["mse_all"], met["reprojection_px2"])
PY

# predict: every sample, then the run's test split; h5py reads both.
"$fxr" predict --model "$work/full" --data "$work/d.h5" -o "$work/pred.h5" >"$work/pred.out" 2>/dev/null || fail "predict"
"$fxr" predict --model "$work/full" --data "$work/d.h5" -o "$work/pred_test.h5" --split test >/dev/null 2>&1 || fail "predict test"
/usr/bin/python3 - "$work" <<'PY' || fail "predictions"
import sys, json, h5py, numpy as np
w = sys.argv[1]
with h5py.File(f"{w}/pred.h5") as p, h5py.File(f"{w}/d.h5") as d, h5py.File(f"{w}/pred_test.h5") as t:
    assert p["weights"].shape == (1500, 53) and (p["weights"][()] >= 0).all() and (p["weights"][()] <= 1).all()
    assert (p["weights"][()] == 0).mean() > 0.05  # the clamped linear output: inactive targets read exactly 0
    assert np.array_equal(p["truth"][()], d["weights"][()])
    assert list(p.attrs["blendshape_names"]) == list(d.attrs["blendshape_names"])
    test = json.load(open(f"{w}/full/split.json"))["test"]
    assert list(t["index"][()]) == test
    assert np.abs(t["weights"][()] - p["weights"][()][test]).max() < 1e-6  # same model (batching moves last bits)
    mse = ((t["weights"][()] - t["truth"][()]) ** 2).mean()
    met = json.load(open(f"{w}/full/metrics.json"))
    assert abs(mse - met["mse_all"]) < 1e-6, (mse, met["mse_all"])
print("ok: predictions")
PY

# The ablation, one epoch each: tables with every variant and the three
# references (the plain MLP in PyTorch, scripts/reference_train.py mlp).
"$fxr" ablate --data "$work/d.h5" --config "$work/train.yaml" --out "$work/ablation" --epochs 1 --character "$character" \
  --reference-mlp "$scripts/reference_train.py" 2>"$work/ablate.log" || { tail -5 "$work/ablate.log"; fail "ablate"; }
[ "$(wc -l < "$work/ablation/ablation.csv")" -eq 7 ] || fail "ablation.csv rows"
for v in none conv full "plain MLP (PyTorch reference)" "least squares" "mean weights"; do
  grep -q "^| $v |" "$work/ablation/ablation.md" || fail "ablation.md lacks $v"
done
grep -q "^| jawOpen | " "$work/ablation/ablation.md" || fail "ablation.md lacks the per-target R2 rows"
/usr/bin/python3 - "$work" <<'PY' || fail "the plain-MLP reference"
import sys, json
r = json.load(open(f"{sys.argv[1]}/ablation/mlp_reference.json"))
assert r["samples"] == len(json.load(open(f"{sys.argv[1]}/ablation/full/split.json"))["test"]) and 0 < r["mse_all"] < 0.1, r
assert len(r["per_target_r2"]) == 53 and r["parameters"] == 136 * 512 + 512 + 512 * 512 + 512 + 512 * 53 + 53
PY
[ -s "$work/ablation/curves.png" ] && [ -s "$work/ablation/conv/best.pt" ] || fail "ablation outputs"
cp "$work/ablation/ablation.csv" "$work/ablation1.csv"
"$fxr" ablate --data "$work/d.h5" --config "$work/train.yaml" --out "$work/ablation" --epochs 1 --character "$character" \
  --reference-mlp "$scripts/reference_train.py" --resume 2>"$work/ablate2.log" || fail "ablate --resume"
grep -q "epoch [0-9]*/1: loss" "$work/ablate2.log" && fail "ablate --resume retrained finished runs"
cmp -s "$work/ablation/ablation.csv" "$work/ablation1.csv" || fail "ablate --resume changed the table"
"$fxr" ablate domain --unseen "$work/unseen.h5" --data "$work/d.h5" --config "$work/train.yaml" --out "$work/domain" \
  --epochs 1 --character "$character" 2>"$work/domain.log" || { tail -5 "$work/domain.log"; fail "ablate domain"; }
for r in reference projected noise; do grep -q "^| $r |" "$work/domain/domain.md" || fail "domain.md lacks $r"; done
grep -q "^| jawOpen |" "$work/domain/domain.md" || fail "domain.md lacks per-target rows"
echo "ok: ablation and domain tables"

# Detector conventions from a small detector set (renders + dlib), then a
# run on the projected set mapped through them, and the domain study's row.
sed 's/^landmarks: projected/landmarks: detector/; s/^face_box: projected/face_box: detector/' "$work/fast.yaml" > "$work/detector.yaml"
"$fxr" datagen --config "$work/detector.yaml" --character "$character" --count 400 --seed 9 -o "$work/calib.h5" 2>/dev/null \
  || fail "datagen calibration"
"$fxr" conventions fit --data "$work/calib.h5" -o "$work/conv.json" >"$work/conv.out" 2>&1 || { cat "$work/conv.out"; fail "conventions fit"; }
grep -q "px before, .* px after" "$work/conv.out" || fail "conventions fit prints no residual"
"$fxr" train --data "$work/d.h5" --config "$work/train.yaml" --landmarks mapped --conventions "$work/conv.json" \
  --out "$work/mapped" --epochs 1 --character "$character" >/dev/null 2>&1 || fail "train mapped"
cmp -s "$work/conv.json" "$work/mapped/conventions.json" || fail "the mapped run does not keep its conventions"
# A run on the detector's own points given the conventions keeps them for
# retarget's refinement and trains exactly as without them; without them,
# --refine map says which flag is missing.
for c in with without; do
  flags=(); [ $c = with ] && flags=(--conventions "$work/conv.json")
  "$fxr" train --data "$work/calib.h5" --config "$work/train.yaml" --out "$work/detector_$c" --epochs 1 \
    --character "$character" "${flags[@]}" >/dev/null 2>&1 || fail "train detector $c conventions"
done
cmp -s "$work/detector_with/best.pt" "$work/detector_without/best.pt" || fail "the conventions changed a detector run's training"
cmp -s "$work/conv.json" "$work/detector_with/conventions.json" || fail "the detector run does not keep its conventions"
[ ! -e "$work/detector_without/conventions.json" ] || fail "a run without conventions has a conventions.json"
"$fxr" render --character "$character" --weights mouthSmileLeft=0.6,mouthSmileRight=0.6 --size 256 -o "$work/face.png" \
  >/dev/null 2>&1 || fail "render a face"
"$fxr" retarget --model "$work/detector_with" --input "$work/face.png" --reasonable "$configs/reasonable.yaml" \
  -o "$work/detector.csv" >/dev/null 2>&1 || fail "retarget refined with a detector run's conventions"
"$fxr" retarget --model "$work/detector_with" --input "$work/face.png" --reasonable "$configs/reasonable.yaml" \
  --refine none -o "$work/detector_plain.csv" >/dev/null 2>&1 || fail "retarget a detector run plainly"
cmp -s "$work/detector.csv" "$work/detector_plain.csv" && fail "a detector run's --refine map read as --refine none"
expect_error "refine a detector run without conventions" "or with --conventions for any source" "$work/d2.csv" \
  "$fxr" retarget --model "$work/detector_without" --input "$work/face.png" --reasonable "$configs/reasonable.yaml" \
  -o "$work/d2.csv"
# predict --landmarks run reads a dataset as the trainer scored its test split
# (mapped, with the same seeded noise): the run's own figures to the bit; the
# file's points as they are (projected, not mapped) read otherwise; an .onnx
# file, which records no landmark source, is refused.
"$fxr" predict --model "$work/mapped" --data "$work/d.h5" --split test --landmarks run -o "$work/pred_run.h5" \
  >/dev/null 2>&1 || fail "predict --landmarks run"
"$fxr" predict --model "$work/mapped" --data "$work/d.h5" --split test -o "$work/pred_file.h5" >/dev/null 2>&1 \
  || fail "predict mapped run, file landmarks"
/usr/bin/python3 - "$work" <<'PY' || fail "predict --landmarks run"
import sys, json, h5py
w = sys.argv[1]
met = json.load(open(f"{w}/mapped/metrics.json"))
with h5py.File(f"{w}/pred_run.h5") as r, h5py.File(f"{w}/pred_file.h5") as f:
    run = ((r["weights"][()] - r["truth"][()]) ** 2).mean()
    plain = ((f["weights"][()] - f["truth"][()]) ** 2).mean()
assert abs(run - met["mse_all"]) < 1e-7, (run, met["mse_all"])
assert abs(plain - run) > 1e-5, (plain, run)
print("ok: predict --landmarks run", run, "file landmarks", plain)
PY
"$fxr" export-onnx --model "$work/mapped" -o "$work/mapped.onnx" >/dev/null 2>&1 || fail "export mapped"
expect_error "--landmarks run of an .onnx" "--landmarks run needs a run directory" "$work/p.h5" \
  "$fxr" predict --model "$work/mapped.onnx" --data "$work/d.h5" --landmarks run -o "$work/p.h5"
"$fxr" ablate domain --unseen "$work/calib.h5" --data "$work/d.h5" --config "$work/train.yaml" --out "$work/domain2" \
  --mapped-conventions "$work/conv.json" --epochs 1 --character "$character" 2>/dev/null || fail "ablate domain with mapped"
grep -q "^| mapped |" "$work/domain2/domain.md" || fail "domain.md lacks mapped"
/usr/bin/python3 - "$work" <<'PY'
import sys, json
w = sys.argv[1]
c = json.load(open(f"{w}/conv.json"))
c["character_hash"] = "0123456789abcdef"
json.dump(c, open(f"{w}/conv_other.json", "w"))
PY

# Bad input: one line, non-zero exit.
/usr/bin/python3 - "$work" <<'PY'
import sys, h5py, numpy as np
w = sys.argv[1]
with h5py.File(f"{w}/d.h5") as d:
    for name, edit in (("nolandmarks", "drop"), ("nan", "nan"), ("noprojected", "drop_projected")):
        with h5py.File(f"{w}/{name}.h5", "w") as o:
            for k, v in d.attrs.items():
                o.attrs[k] = v
            for k in d:
                if (edit, k) in (("drop", "landmarks"), ("drop_projected", "landmarks_projected")):
                    continue
                a = d[k][()]
                if edit == "nan" and k == "landmarks":
                    a[5, 3, 0] = np.nan
                o[k] = a
PY
sed '/  jawOpen: mouth/d' "$configs/regions.yaml" > "$work/regions_other.yaml"
printf 'regions: regions_other.yaml\n' > "$work/other.yaml"
printf 'epochs: 1\nbatchsize: 4\n' > "$work/typo.yaml"
o="$work/bad"
expect_error "unknown variant" "unknown network variant 'huge'" "$o" "$fxr" train --data "$work/d.h5" --variant huge --out "$o" --character "$character"
expect_error "missing HDF5 dataset" "no /landmarks dataset" "$o" "$fxr" train --data "$work/nolandmarks.h5" --out "$o" --character "$character"
expect_error "NaN landmarks" "sample 5 has a non-finite value" "$o" "$fxr" train --data "$work/nan.h5" --config "$work/train.yaml" --out "$o" --character "$character"
expect_error "other blendshape set" "'jawOpen' of the data is not mapped" "$o" "$fxr" train --data "$work/d.h5" --config "$work/other.yaml" --out "$o" --character "$character"
expect_error "unknown config key" "batchsize" "$o" "$fxr" train --data "$work/d.h5" --config "$work/typo.yaml" --out "$o" --character "$character"
expect_error "missing dataset file" "no such file" "$o" "$fxr" train --data "$work/none.h5" --out "$o" --character "$character"
expect_error "resume as another variant" "holds a 'full' run, not 'conv'" "" "$fxr" train --data "$work/d.h5" --config "$work/train.yaml" --variant conv --out "$work/full" --resume --character "$character"
expect_error "run exists" "already holds a run" "" "$fxr" train --data "$work/d.h5" --config "$work/train.yaml" --out "$work/full" --character "$character"
cp -r "$work/full" "$work/mixed" && cp "$work/ablation/conv/best.pt" "$work/mixed/best.pt"
expect_error "checkpoint replaced" "not the checkpoint model.json records" "$work/p.h5" "$fxr" predict --model "$work/mixed" --data "$work/d.h5" -o "$work/p.h5"
# A run of an fxr that recorded no checkpoint hashes: torch's own checks.
/usr/bin/python3 -c 'import json, sys; m = json.load(open(sys.argv[1])); del m["checkpoints"]; json.dump(m, open(sys.argv[1], "w"))' \
  "$work/mixed/model.json" || fail "model.json edit"
expect_error "checkpoint of another variant" "a checkpoint of another variant?" "$work/p.h5" "$fxr" predict --model "$work/mixed" --data "$work/d.h5" -o "$work/p.h5"
printf 'not a checkpoint' > "$work/mixed/best.pt"
expect_error "corrupt checkpoint" "not a torch checkpoint" "$work/p.h5" "$fxr" predict --model "$work/mixed" --data "$work/d.h5" -o "$work/p.h5"
expect_error "no run directory" "no such run directory" "$work/p.h5" "$fxr" predict --model "$work/nothing" --data "$work/d.h5" -o "$work/p.h5"
expect_error "conventions from projected points" "no detector landmarks" "$work/c.json" "$fxr" conventions fit --data "$work/d.h5" -o "$work/c.json"
expect_error "conventions without projected points" "no /landmarks_projected dataset" "$work/c.json" "$fxr" conventions fit --data "$work/noprojected.h5" -o "$work/c.json"
expect_error "mapped without conventions" "needs the key 'conventions'" "$o" "$fxr" train --data "$work/d.h5" --landmarks mapped --out "$o" --character "$character"
expect_error "conventions of another character" "made with another character" "$o" "$fxr" train --data "$work/d.h5" --config "$work/train.yaml" --landmarks mapped --conventions "$work/conv_other.json" --out "$o" --character "$character"
expect_error "not a conventions file" "not a conventions file" "$o" "$fxr" train --data "$work/d.h5" --config "$work/train.yaml" --landmarks mapped --conventions "$work/train.yaml" --out "$o" --character "$character"
echo "PASS"
