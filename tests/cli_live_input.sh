#!/usr/bin/env bash
# Live input on loopback, on the model cli_retarget.sh trained: ffmpeg streams
# a 640x480 clip of cap12 at its frame rate over UDP (MPEG-TS), fxr reads the
# stream as it arrives and sends VMC to an independent OSC reader. Checked:
# every frame the stream carried is processed or counted as dropped, none
# twice or out of order, each processed frame reads as the file's frame of
# that number does, a bundle per frame with a face, the latency recorded per
# frame; the stream's end and SIGINT both end cleanly with a complete CSV.
# The latency target is measured by scripts/bench.sh live, not here.
# Usage: cli_live_input.sh FXR CHARACTER RUN VIDEO WORKDIR
set -u
fxr=$1 model=$3 video=$4 work=$5
source "$(dirname "$0")/cli_lib.sh"
[ -f "$model/model.json" ] || fail "$model: no run (cli_retarget trains it)"
command -v ffmpeg >/dev/null || fail "no ffmpeg (scripts/setup.sh installs it)"
rm -rf "$work" && mkdir -p "$work"
frames=150  # 6 s at 25 fps
ffmpeg -loglevel error -i "$video" -frames:v $frames -an -vf scale=640:480 -c:v mpeg4 -q:v 2 "$work/clip.mp4" ||
  fail "could not cut the clip"
"$fxr" retarget --model "$model" --input "$work/clip.mp4" -o "$work/file.csv" 2>/dev/null || fail "retarget the clip"

port() { echo $((20000 + ($$ + $1) % 20000)); }
# listening PORT: until a UDP socket is bound to PORT (fxr opens the stream
# once its model and detector have loaded; what a UDP sender sends before is
# lost), 60 s at most.
listening() {
  local hex
  hex=$(printf ':%04X ' "$1")
  for _ in $(seq 600); do grep -q "$hex" /proc/net/udp && return 0; sleep 0.1; done
  return 1
}
stream() {  # stream PORT [ffmpeg input options]: the clip at its rate, one frame a keyframe every 12
  ffmpeg -loglevel error -re "${@:2}" -i "$work/clip.mp4" -an -c:v mpeg2video -q:v 3 -g 12 -f mpegts \
    "udp://127.0.0.1:$1?pkt_size=1316"
}

# --- The whole clip, to its end, with VMC.
port_file=$work/osc_port
/usr/bin/python3 "$(dirname "$0")/osc_receiver.py" "$port_file" "$work/received.json" 8 &
receiver=$!
for _ in $(seq 50); do [ -s "$port_file" ] && break; sleep 0.1; done
udp=$(port 1)
"$fxr" retarget --model "$model" --input "udp://127.0.0.1:$udp?fifo_size=100000&overrun_nonfatal=1" -o "$work/live.csv" \
  --json "$work/live.json" --vmc "127.0.0.1:$(cat "$port_file")" 2>"$work/live.log" &
reader=$!
listening "$udp" || { kill $reader $receiver; fail "fxr never opened udp port $udp: $(cat "$work/live.log")"; }
stream "$udp" || fail "ffmpeg could not stream"
wait $reader || { cat "$work/live.log"; kill $receiver; fail "retarget of the stream"; }
wait $receiver || fail "OSC receiver"
grep "live:" "$work/live.log" || fail "no live summary: $(cat "$work/live.log")"
/usr/bin/python3 - "$work" $frames <<'PY' || fail "live rows"
import csv, json, re, sys
import numpy as np
w, sent = sys.argv[1], int(sys.argv[2])
log = open(f"{w}/live.log").read()
m = re.search(r"live: (\d+) frames processed, (\d+) dropped .*median ([\d.]+) ms, p95 ([\d.]+) ms", log)
processed, dropped, median, p95 = int(m[1]), int(m[2]), float(m[3]), float(m[4])
rows = list(csv.DictReader(open(f"{w}/live.csv")))
frame = [int(r["frame"]) for r in rows]
time = [float(r["time_s"]) for r in rows]
assert len(rows) == processed, (len(rows), processed)
# Processed or dropped, never twice, in order: frame numbers strictly rise,
# and with the drops they account for the stream (UDP may lose the head).
assert all(b > a for a, b in zip(frame, frame[1:])), frame
assert all(b > a for a, b in zip(time, time[1:])), time
assert processed + dropped == frame[-1] + 1, (processed, dropped, frame[-1])
assert sent - 5 <= frame[-1] + 1 <= sent, (frame[-1], sent)
assert processed >= sent / 2, (processed, sent)
# Arrival times follow the stream's 25 fps (paced by ffmpeg -re) between the
# decoder's first burst and the demuxer's last frames (held until the timeout).
mid = slice(len(frame) // 4, 3 * len(frame) // 4)
rate = (frame[mid][-1] - frame[mid][0]) / (time[mid][-1] - time[mid][0])
assert 22 < rate < 28, rate
# Frame n of the stream reads as frame n of the file (the first frames may be
# the stream's lost head: matched by the best shift in 0..5).
fil = list(csv.DictReader(open(f"{w}/file.csv")))
def col(rs, idx, n): return np.array([float(rs[i][n] or 0) for i in idx])
best = max(range(6), key=lambda s: np.corrcoef(col(rows, range(len(rows)), "jawOpen"),
                                                 col(fil, [min(f + s, len(fil) - 1) for f in frame], "jawOpen"))[0, 1])
idx = [min(f + best, len(fil) - 1) for f in frame]
r = np.corrcoef(col(rows, range(len(rows)), "jawOpen"), col(fil, idx, "jawOpen"))[0, 1]
assert r > 0.95, (best, r)
j = json.load(open(f"{w}/live.json"))
lat = [x["latency_ms"] for x in j]
assert len(j) == processed and [x["frame"] for x in j] == frame and min(lat) > 0, (len(j), min(lat))
assert abs(np.sort(lat)[len(lat) // 2] - median) < 0.1, (median, np.median(lat))
got = json.load(open(f"{w}/received.json"))
found = [r for r in rows if r["face_found"] == "1"]
assert len(got["packets"]) == len(found), (len(got["packets"]), len(found))
print("live: %d of %d frames processed, %d dropped, in order; jawOpen against the file's frames r %.3f (shift %d); "
      "%d VMC bundles; latency median %.1f ms, p95 %.1f ms" % (processed, sent, dropped, r, best, len(got["packets"]),
                                                               median, p95))
PY

# --- SIGINT mid-stream: exit 0, a complete CSV up to the last frame, no temporary file.
udp=$(port 2)
"$fxr" retarget --model "$model" --input "udp://127.0.0.1:$udp" -o "$work/stopped.csv" --json "$work/stopped.json" \
  2>"$work/stopped.log" &
reader=$!
listening "$udp" || { kill $reader; fail "fxr never opened udp port $udp: $(cat "$work/stopped.log")"; }
stream "$udp" &
sender=$!
sleep 2  # ~50 frames in
kill -INT $reader
wait $reader || { kill $sender; cat "$work/stopped.log"; fail "SIGINT: non-zero exit"; }
kill $sender 2>/dev/null; wait $sender 2>/dev/null
grep -q "ended by Ctrl-C" "$work/stopped.log" || fail "SIGINT: not reported: $(cat "$work/stopped.log")"
ls -a "$work" | grep -q '\.tmp-' && fail "SIGINT left a temporary file: $(ls -a "$work")"
/usr/bin/python3 - "$work" $frames <<'PY' || fail "SIGINT rows"
import csv, json, re, sys
w, sent = sys.argv[1], int(sys.argv[2])
n = int(re.search(r"live: (\d+) frames processed", open(f"{w}/stopped.log").read())[1])
rows = list(csv.DictReader(open(f"{w}/stopped.csv")))
assert len(rows) == n == len(json.load(open(f"{w}/stopped.json"))) and 0 < n < sent, (len(rows), n)
assert all(len(r) == len(rows[0]) and None not in r.values() for r in rows)
print("SIGINT: %d frames, CSV and JSON complete" % n)
PY

# --- What a live input cannot do, in one line each.
out=$work/bad.csv
expect_error "live preview" "--preview: for a file, not a live input" "$out" \
  "$fxr" retarget --model "$model" --input "udp://127.0.0.1:$(port 3)" -o "$out" --preview "$work/p.mp4"
expect_error "live calibrate" "--calibrate: for a file" "$out" \
  "$fxr" retarget --model "$model" --input "udp://127.0.0.1:$(port 3)" -o "$out" --calibrate
expect_error "bad camera" "a camera is camera:N" "$out" "$fxr" retarget --model "$model" --input camera:front -o "$out"
expect_error "no camera" "cannot open /dev/video99" "$out" "$fxr" retarget --model "$model" --input camera:99 -o "$out"
expect_error "evaluate live" "is a live input" "" "$fxr" evaluate --model "$model" --input camera:0
echo "live input: ok"
