#!/usr/bin/env bash
# Full disks and concurrent runs, on a small tmpfs the test mounts (root, as
# CI runs; skipped otherwise). A write that fails is one line naming the file
# and the cause; nothing that looks complete is left; after space is freed,
# datagen --resume and train --resume finish byte-identical to uninterrupted
# runs. Two datagens into one output are refused with one line (a lock).
# Usage: cli_full_disk.sh FXR CHARACTER.glb WORKDIR CONFIGS_DIR VIDEO
set -u
fxr=$1 character=$2 work=$3 configs=$4 video=$5
source "$(dirname "$0")/cli_lib.sh"
[ "$(id -u)" = 0 ] || { echo "skipped: mounting a tmpfs needs root"; exit 77; }
mnt=$work/mnt
cleanup() { umount "$mnt" 2>/dev/null; }
trap cleanup EXIT
umount "$mnt" 2>/dev/null
rm -rf "$work" && mkdir -p "$mnt"
fast_datagen_config "$work/fast.yaml" 25
datagen=("$fxr" datagen --config "$work/fast.yaml" --character "$character" --count 400 --seed 5 --threads 2)
"${datagen[@]}" -o "$work/ref.h5" 2>/dev/null || fail "reference datagen"
ref_kb=$(( $(stat -c %s "$work/ref.h5") / 1024 ))

# full_write WHAT KB OUT CMD...: on a tmpfs of KB, CMD fails with one line
# naming a file under the mount and the cause, and leaves no OUT and no
# temporary file.
full_write() {
  local what=$1 kb=$2 out=$3
  shift 3
  umount "$mnt" 2>/dev/null
  mount -t tmpfs -o size=${kb}k tmpfs "$mnt" || fail "mount"
  local err rc
  "$@" >/dev/null 2>"$work/stderr"
  rc=$?
  err=$(grep -v -E -e '^\[' -e ': [0-9]+/[0-9]+ \([0-9]+%\)' "$work/stderr")  # not log or progress lines
  [ "$rc" -ne 0 ] || fail "$what: exit 0 on a full disk"
  [ "$(printf '%s\n' "$err" | grep -c .)" -eq 1 ] || fail "$what: expected one error line, got: $err"
  case "$err" in "fxr: error: "*"$mnt/"*": No space left on device") ;; *) fail "$what: '$err' names no file and cause" ;; esac
  [ -e "$out" ] && fail "$what: left $out"
  [ -z "$(find "$mnt" -name '.*.tmp-*')" ] || fail "$what: left temporary files: $(find "$mnt" -name '.*.tmp-*')"
  echo "ok: $what -> $err"
}
grow() { mount -o remount,size=$1 "$mnt" || fail "remount"; }

# datagen: out of space in the part files, then in the dataset itself.
full_write "datagen, parts" $((ref_kb / 3)) "$mnt/d.h5" "${datagen[@]}" -o "$mnt/d.h5"
grow 64m
"${datagen[@]}" -o "$mnt/d.h5" --resume 2>/dev/null || fail "datagen --resume after freeing space"
cmp -s "$mnt/d.h5" "$work/ref.h5" || fail "resumed dataset differs from the uninterrupted one"
echo "ok: datagen --resume after a full disk: same bytes"
full_write "datagen, dataset" $((ref_kb * 3 / 2)) "$mnt/d.h5" "${datagen[@]}" -o "$mnt/d.h5"
[ -d "$mnt/d.h5.parts" ] || fail "datagen, dataset: the part files are gone"
grow 64m
"${datagen[@]}" -o "$mnt/d.h5" --resume 2>/dev/null || fail "datagen --resume after a full disk at the end"
cmp -s "$mnt/d.h5" "$work/ref.h5" || fail "resumed dataset (full at the end) differs"
echo "ok: datagen --resume after a full disk at the end: same bytes"

# train: the reference run, then one on a disk that fills during epoch 2.
printf 'regions: %s/regions.yaml\nthreads: 2\n' "$configs" > "$work/train.yaml"
train=("$fxr" train --data "$work/ref.h5" --config "$work/train.yaml" --epochs 3 --character "$character")
"${train[@]}" --out "$work/ref_run" >/dev/null 2>&1 || fail "reference train"
"$fxr" train --data "$work/ref.h5" --config "$work/train.yaml" --epochs 1 --character "$character" \
  --out "$work/one_epoch" >/dev/null 2>&1 || fail "one-epoch train"
epoch_kb=$(du -sk "$work/one_epoch" | cut -f1)
full_write "train" $((epoch_kb * 3 / 2)) "$mnt/run/metrics.json" "${train[@]}" --out "$mnt/run"
grow 64m
"${train[@]}" --out "$mnt/run" --resume >/dev/null 2>&1 || fail "train --resume after freeing space"
for f in best.pt last.pt per_target.csv split.json; do
  cmp -s "$mnt/run/$f" "$work/ref_run/$f" || fail "resumed run's $f differs from the uninterrupted run's"
done
[ -z "$(find "$mnt/run" -name '.*')" ] || fail "train left staged files: $(find "$mnt/run" -name '.*')"
echo "ok: train --resume after a full disk: same checkpoints and figures"

# retarget: the outputs are all or nothing.
full_write "retarget" 64 "$mnt/r.csv" "$fxr" retarget --model "$work/ref_run" --character "$character" --refine none \
  --input "$video" -o "$mnt/r.csv" --preview "$mnt/r.mp4"
[ -e "$mnt/r.mp4" ] && fail "retarget left its preview"
full_write "retarget preview" 64 "$mnt/r.mp4" "$fxr" retarget --model "$work/ref_run" --character "$character" \
  --refine none --input "$video" -o "$work/r.csv" --preview "$mnt/r.mp4"

# Concurrency: a second datagen into an output in use, or a second --resume, is refused.
umount "$mnt"
long=("$fxr" datagen --config "$work/fast.yaml" --character "$character" --count 20000 --seed 6 --threads 1 -o "$work/c.h5")
"${long[@]}" 2>/dev/null &
first=$!
for _ in $(seq 100); do [ -e "$work/c.h5.parts/lock" ] && break; sleep 0.1; done
expect_error "second datagen" "in use by another fxr datagen" "" "${long[@]}"
expect_error "second --resume" "in use by another fxr datagen" "" "${long[@]}" --resume
kill -0 $first 2>/dev/null || fail "the first datagen ended before the checks (make it longer)"
# Killed, it leaves its parts for --resume and no dataset; the kernel drops its lock.
kill $first && wait $first
[ ! -e "$work/c.h5" ] && [ -d "$work/c.h5.parts" ] || fail "a killed datagen left a dataset or no parts"
expect_error "after the kill, without --resume" "pass --resume" "$work/c.h5" "${long[@]}"
echo "ok: concurrent datagen refused; a killed one is resumable"
