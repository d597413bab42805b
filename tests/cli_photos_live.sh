#!/usr/bin/env bash
# What a user meets in the first hour, on the model cli_retarget.sh trained:
# real photos read as photos (a file column, nothing learnt across images,
# every face of an image), the run from any folder (it records its character)
# and after `cmake --install`, live output over the VMC protocol decoded by an
# independent OSC reader (python3) and checked against the CSV of the same run,
# and --calibrate's straight ahead.
# Usage: cli_photos_live.sh FXR CHARACTER RUN VIDEO PHOTOS_DIR WORKDIR BUILD_DIR
set -u
fxr=$1 character=$2 model=$3 video=$4 photos=$5 work=$6 build=$7
source "$(dirname "$0")/cli_lib.sh"
[ -f "$model/model.json" ] || fail "$model: no run (cli_retarget trains it)"
[ -f "$photos/audrey.jpg" ] || fail "$photos: no photos (scripts/fetch_media.sh)"
rm -rf "$work" && mkdir -p "$work/photos"
model=$(realpath "$model") video=$(realpath "$video") fxr=$(realpath "$fxr")

# --- Photos: a folder of real photos, one unreadable, read from elsewhere.
for p in audrey.jpg cage2_crop.jpg franck_02045.jpg franck_03979.jpg kim1_crop.jpg obama4_crop.jpg; do
  cp "$photos/$p" "$work/photos/"
done
printf 'not a jpeg' > "$work/photos/broken.jpg"
mkdir -p "$work/elsewhere"
# From another folder, without --character: the run names its character.
(cd "$work/elsewhere" && "$fxr" retarget --model "$model" --input ../photos -o ../photos.csv --json ../photos.json \
  2>../photos.log) || { cat "$work/photos.log"; fail "retarget photos from another folder"; }
grep -q "broken.jpg.*face_found 0" "$work/photos.log" || fail "no warning naming broken.jpg: $(cat "$work/photos.log")"
"$fxr" retarget --model "$model" --input "$work/photos" -o "$work/photos_ema.csv" --ema 0.2 \
  --preview "$work/sheet.png" 2>/dev/null || fail "retarget photos --ema --preview"
/usr/bin/python3 -c "import cv2, sys; im = cv2.imread(sys.argv[1]); assert im is not None and im.shape[0] > 2 * 256 and im.shape[1] > 3 * 512, None if im is None else im.shape" \
  "$work/sheet.png" || fail "photos --preview: no contact sheet of 6 faces"
cmp -s "$work/photos.csv" "$work/photos_ema.csv" || fail "photos: --ema or --preview changed the rows"
"$fxr" retarget --model "$model" --input "$work/photos/kim1_crop.jpg" -o "$work/kim.csv" 2>/dev/null \
  || fail "retarget one photo"
# A photo with the same face twice, side by side.
/usr/bin/python3 - "$photos/audrey_crop.jpg" "$work/twice/twice.png" <<'PY' || fail "could not make the two-face photo"
import os, sys, cv2, numpy as np
im = cv2.imread(sys.argv[1])
h, w = im.shape[:2]
im = im[:, : w - w % 8]
os.makedirs(os.path.dirname(sys.argv[2]), exist_ok=True)
cv2.imwrite(sys.argv[2], np.hstack([im, im]))
PY
"$fxr" retarget --model "$model" --input "$work/twice" --all-faces -o "$work/twice.csv" --json "$work/twice.json" \
  2>/dev/null || fail "retarget --all-faces"
/usr/bin/python3 - "$work" <<'PY' || fail "photo rows"
import csv, json, sys
import numpy as np
w = sys.argv[1]
rows = list(csv.DictReader(open(f"{w}/photos.csv")))
files = [r["file"] for r in rows]
assert files == ["audrey.jpg", "broken.jpg", "cage2_crop.jpg", "franck_02045.jpg", "franck_03979.jpg",
                 "kim1_crop.jpg", "obama4_crop.jpg"], files
assert list(rows[0])[0] == "file" and "frame" not in rows[0] and "time_s" not in rows[0], list(rows[0])[:3]
by = {r["file"]: r for r in rows}
assert by["broken.jpg"]["face_found"] == "0", by["broken.jpg"]
assert all(by[f]["face_found"] == "1" for f in files if f != "broken.jpg"), [r["face_found"] for r in rows]
# The same image gives the same row alone as inside the folder.
alone = list(csv.DictReader(open(f"{w}/kim.csv")))
assert len(alone) == 1 and alone[0] == by["kim1_crop.jpg"], (alone, by["kim1_crop.jpg"])
# Blink and gaze from each face alone: franck_03979 has his eyes shut, the
# others are open-eyed portraits.
blink = {f: (float(by[f]["eyeBlinkLeft"]) + float(by[f]["eyeBlinkRight"])) / 2 for f in files if f != "broken.jpg"}
print("photos: blink " + ", ".join("%s %.2f" % (f, b) for f, b in blink.items()))
assert blink["franck_03979.jpg"] > 0.8, blink
assert all(b < 0.3 for f, b in blink.items() if f != "franck_03979.jpg"), blink
up = [float(by[f][n]) for f in files if f not in ("broken.jpg", "franck_03979.jpg")
      for n in ("eyeLookUpLeft", "eyeLookUpRight")]
print("photos: mean eyeLookUp on the open-eyed portraits %.3f" % np.mean(up))
assert np.mean(up) < 0.15, up
j = json.load(open(f"{w}/photos.json"))
assert [x["file"] for x in j] == files and j[1]["face_found"] is False and len(j[0]["box"]) == 4
# Two copies of one face: two rows, face 0 and 1, boxes one image width apart, the same reading.
t = list(csv.DictReader(open(f"{w}/twice.csv")))
assert [r["file"] for r in t] == ["twice.png", "twice.png"] and [r["face"] for r in t] == ["0", "1"], t
names = [n for n in list(t[0])[6:-4]]
assert len(names) == 53 and names[0] == "browDownLeft", names[:2]
a, b = (np.array([float(r[n]) for n in names]) for r in t)
lefts = sorted(float(r["box_left"]) for r in t)
import cv2
width = cv2.imread(f"{w}/twice/twice.png").shape[1] / 2
print("two copies: box lefts %s (half width %d), weight difference max %.4f mean %.4f, yaw %s" %
      (lefts, width, np.abs(a - b).max(), np.abs(a - b).mean(), [r["yaw"] for r in t]))
assert abs(lefts[1] - lefts[0] - width) < 8, (lefts, width)
# dlib's HOG boxes are not exactly shift-equivariant (here 4 px apart), and
# the landmarks follow the box a little: agreement, not identity.
assert np.abs(a - b).max() < 0.15 and np.abs(a - b).mean() < 0.02, np.abs(a - b)
assert abs(float(t[0]["yaw"]) - float(t[1]["yaw"])) < 2, [r["yaw"] for r in t]
PY
echo "photos: a file column, an unreadable image as a row without a face, the same row alone and in a folder, two faces"
# The photos' straight ahead: portraits look at the camera, and drive the
# avatar facing forward; --no-pose-calibration keeps the camera's pose.
"$fxr" retarget --model "$model" --input "$work/photos" -o "$work/photos_camera.csv" --no-pose-calibration 2>/dev/null ||
  fail "retarget photos --no-pose-calibration"
/usr/bin/python3 - "$work/photos.csv" "$work/photos_camera.csv" <<'PY' || fail "photo pose"
import csv, sys
import numpy as np
ahead, camera = ([float(r["pitch"]) for r in csv.DictReader(open(f)) if r["face_found"] == "1"] for f in sys.argv[1:])
print("photos: median pitch %.1f against the portraits' straight ahead, %.1f against the camera" %
      (np.median(ahead), np.median(camera)))
assert len(ahead) == 6 and abs(np.median(ahead)) <= 5, ahead
assert np.median(camera) < -10 and all(c < a for a, c in zip(ahead, camera)), (ahead, camera)
PY
out=$work/bad.csv
expect_error "photos with a video preview" "a .png contact sheet" "$out" \
  "$fxr" retarget --model "$model" --input "$work/photos" -o "$out" --preview "$work/bad.mp4"
expect_error "photos with --glb" "for a sequence" "$out" \
  "$fxr" retarget --model "$model" --input "$work/photos" -o "$out" --glb "$work/bad.glb"
expect_error "all faces of a video" "--all-faces: for photos" "$out" \
  "$fxr" retarget --model "$model" --input "$video" -o "$out" --all-faces
expect_error "photos of a video" "--photos" "$out" "$fxr" retarget --model "$model" --input "$video" -o "$out" --photos

# --- The run's character: a run without the record, and a moved character.
cp -r "$model" "$work/norecord"
/usr/bin/python3 - "$work/norecord/model.json" "$character" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
import os
assert m["character_file"] == os.path.normpath(os.path.abspath(sys.argv[2])), (m["character_file"], sys.argv[2])
m["character_file"] = None
json.dump(m, open(sys.argv[1], "w"))
PY
[ $? -eq 0 ] || fail "model.json does not record the character file"
expect_error "run without a character record" "pass --character" "$out" \
  "$fxr" retarget --model "$work/norecord" --input "$work/photos" -o "$out"

# --- Installed: into a temporary prefix, run from a temporary folder.
prefix=$work/prefix
cmake --install "$build" --prefix "$prefix" >/dev/null || fail "cmake --install"
for f in bin/fxr share/fxr/configs/reasonable.yaml share/fxr/configs/regions.yaml share/fxr/configs/train.yaml \
         share/fxr/scripts/reference_train.py; do
  [ -f "$prefix/$f" ] || fail "install: no $f"
done
"$prefix/bin/fxr" retarget --help | grep -q "$prefix/share/fxr" || fail "--help does not say where configs are looked up"
run_dir=$(mktemp -d)
(cd "$run_dir" && "$prefix/bin/fxr" retarget --model "$model" --input "$work/photos/kim1_crop.jpg" -o kim.csv \
  2>/dev/null) || fail "installed fxr from a temporary folder"
cmp -s "$run_dir/kim.csv" "$work/kim.csv" || fail "installed fxr: another result"
# The installed configs are the ones read: a broken installed copy is named.
printf 'exclusive_pair: []\n' > "$prefix/share/fxr/configs/reasonable.yaml"
err=$(cd "$run_dir" && "$prefix/bin/fxr" retarget --model "$model" --input "$work/photos/kim1_crop.jpg" -o x.csv 2>&1)
case "$err" in *"unknown key 'exclusive_pair'"*) ;; *) fail "installed configs/reasonable.yaml not read: $err" ;; esac
rm -rf "$run_dir"
echo "install: $prefix/bin/fxr with share/fxr/{configs,scripts}, runs from any folder"

# --- Live: VMC over OSC/UDP to a receiver on 127.0.0.1, against the CSV.
/usr/bin/python3 - "$video" "$work/clip.mp4" <<'PY' || fail "could not cut a clip"
import sys, cv2
cap = cv2.VideoCapture(sys.argv[1])
out = cv2.VideoWriter(sys.argv[2], cv2.VideoWriter_fourcc(*"mp4v"), 25, (400, 300))
for _ in range(50):
    ok, f = cap.read()
    out.write(f)
out.release()
PY
port_file=$work/port
/usr/bin/python3 "$(dirname "$0")/osc_receiver.py" "$port_file" "$work/received.json" 6 &
receiver=$!
for _ in $(seq 50); do [ -s "$port_file" ] && break; sleep 0.1; done
port=$(cat "$port_file")
"$fxr" retarget --model "$model" --input "$work/clip.mp4" -o "$work/live.csv" --arkit --vmc "127.0.0.1:$port" --realtime \
  2>"$work/live.log" || { kill $receiver; cat "$work/live.log"; fail "retarget --vmc"; }
wait $receiver || fail "OSC receiver"
/usr/bin/python3 - "$work/received.json" "$work/live.csv" <<'PY' || fail "VMC messages"
import csv, json, math, sys
import numpy as np
got = json.load(open(sys.argv[1]))
bundles, times = got["packets"], got["times"]
rows = list(csv.reader(open(sys.argv[2])))
head, rows = rows[0], rows[1:]
shapes = head[2:54]
found = [r for r in rows if r[1] != "0"]
assert len(bundles) == len(found) == 50, (len(bundles), len(found))
# --realtime: the 50 frames of a 25 fps clip arrive over ~1.96 s (unpaced: ~0.7 s here).
span = times[-1] - times[0]
assert span >= 49 / 25 - 0.1, ("--realtime did not pace the clip", span)
for b, r in zip(bundles, found):
    names = [m[0] for m in b]
    assert names == ["/VMC/Ext/Blend/Val"] * 52 + ["/VMC/Ext/Blend/Apply", "/VMC/Ext/Bone/Pos"], names
    assert [m[1][0] for m in b[:52]] == shapes, [m[1][0] for m in b[:52]][:3]
    got = np.array([m[1][1] for m in b[:52]])
    want = np.array([float(x) for x in r[2:54]])
    assert np.abs(got - want).max() <= 5e-5, np.abs(got - want).max()
    bone = b[-1][1]
    assert bone[0] == "Head" and bone[1:4] == [0.0, 0.0, 0.0], bone
    yaw, pitch, roll = (float(x) for x in r[54:57])  # radians
    def rot(axis, a):
        c, s = math.cos(a), math.sin(a)
        return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]), "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
                "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]
    R = rot("y", yaw) @ rot("x", -pitch) @ rot("z", roll)
    w = math.sqrt(max(0.0, 1 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    q = np.array([(R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w), w])
    unity = np.array([q[0], -q[1], -q[2], q[3]])
    got_q = np.array(bone[4:8])
    assert min(np.abs(got_q - unity).max(), np.abs(got_q + unity).max()) < 2e-4, (got_q, unity)
print("vmc: %d bundles of 52 Blend/Val + Apply + Bone/Pos Head; values and head rotation match the CSV; "
      "paced over %.2f s" % (len(bundles), span))
PY
expect_error "bad vmc port" "--vmc 127.0.0.1:notaport" "$out" \
  "$fxr" retarget --model "$model" --input "$work/clip.mp4" -o "$out" --vmc 127.0.0.1:notaport
expect_error "unknown vmc host" "cannot resolve" "$out" \
  "$fxr" retarget --model "$model" --input "$work/clip.mp4" -o "$out" --vmc no-such-host.invalid:39539
expect_error "realtime without vmc" "--realtime" "$out" \
  "$fxr" retarget --model "$model" --input "$work/clip.mp4" -o "$out" --realtime

# --- The straight ahead: by default a sequence's pose is against the running
# median of the pose so far, with --calibrate against the rest frames' median;
# --no-pose-calibration keeps the camera-relative pose (the JSON's camera_pose
# either way). Only the pose columns differ.
"$fxr" retarget --model "$model" --input "$video" -o "$work/run.csv" --json "$work/run.json" 2>/dev/null \
  || fail "retarget (running straight ahead)"
"$fxr" retarget --model "$model" --input "$video" -o "$work/cam.csv" --no-pose-calibration 2>/dev/null \
  || fail "retarget --no-pose-calibration"
"$fxr" retarget --model "$model" --input "$video" -o "$work/cal.csv" --calibrate 2>"$work/cal.log" \
  || { cat "$work/cal.log"; fail "retarget --calibrate"; }
"$fxr" retarget --model "$model" --input "$video" -o "$work/cal_cam.csv" --calibrate --no-pose-calibration 2>/dev/null \
  || fail "retarget --calibrate --no-pose-calibration"
grep "straight ahead" "$work/cal.log" || fail "no straight-ahead line"
/usr/bin/python3 - "$work" <<'PY' || fail "pose calibration"
import csv, json, sys
import numpy as np
w = sys.argv[1]
def rows(name):
    return [r for r in csv.DictReader(open("%s/%s.csv" % (w, name))) if r["face_found"] == "1"]
def pitch(name):
    return np.array([float(r["pitch"]) for r in rows(name)])
def weights(name):
    return [[v for k, v in r.items() if k not in ("yaw", "pitch", "roll")] for r in rows(name)]
run, cam, cal, cal_cam = (pitch(n) for n in ("run", "cam", "cal", "cal_cam"))
print("cap12 median pitch: %.1f deg camera-relative, %.1f from the running straight ahead, %.1f from the rest "
      "frames' (--calibrate)" % (np.median(cam), np.median(run), np.median(cal)))
assert np.median(cam) > 5 and np.median(cal_cam) > 5, (np.median(cam), np.median(cal_cam))  # the webcam sits below him
assert abs(np.median(cal)) < 3 and abs(np.median(run)) < 3, (np.median(cal), np.median(run))
assert abs(run[0]) <= 0.05, run[0]  # the first frame is its own straight ahead (to the median's 0.1-degree bin)
# The head still moves as much: the reference moves slowly, not with the head.
assert abs(np.std(run) - np.std(cam)) < 0.1 * np.std(cam), (np.std(run), np.std(cam))
assert weights("run") == weights("cam"), "the straight ahead changed the weights"
frames = [f for f in json.load(open(w + "/run.json")) if f["face_found"]]
camera = np.array([f["camera_pose"][1] for f in frames])
assert np.abs(camera - cam).max() < 0.01, np.abs(camera - cam).max()
PY
echo "cli_photos_live: ok"
