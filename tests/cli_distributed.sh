#!/usr/bin/env bash
# fxr train --distributed with two real ranks (processes) on this machine:
# the same bytes as one process accumulating the same two parts per step,
# --resume across the two, and the failures: no rendezvous, a rank that dies,
# a run rank 0 refuses, a rank that never comes.
# Usage: cli_distributed.sh FXR CHARACTER WORKDIR CONFIGS_DIR
set -u
fxr=$(readlink -f "$1") character=$(readlink -f "$2") work=$3 configs=$(readlink -f "$4")
rm -rf "$work" && mkdir -p "$work"
source "$(dirname "$0")/cli_lib.sh"
cd "$work" || fail "cd $work"
port=$((30000 + $$ % 20000))

fast_datagen_config fast.yaml
"$fxr" datagen --config fast.yaml --character "$character" --count 1200 --seed 7 -o d.h5 2>/dev/null || fail "datagen"
# A step schedule, so a run may stop after one epoch and resume to two.
common="regions: $configs/regions.yaml
lr_schedule: step
batch: 32"
printf '%s\n' "$common" > ranks.yaml
printf '%s\naccumulate: 2\n' "$common" > acc.yaml
printf '%s\n' "${common/batch: 32/batch: 64}" > whole.yaml

# ranks N CONFIG OUT [fxr train options]: N ranks of fxr train --distributed.
ranks() {
  local n=$1 cfg=$2 out=$3 r pids=() rc=0
  shift 3
  port=$((port + 1))
  for ((r = 0; r < n; ++r)); do
    MASTER_ADDR=127.0.0.1 MASTER_PORT=$port WORLD_SIZE=$n RANK=$r \
      "$fxr" train --distributed --data d.h5 --config "$cfg" --out "$out" --character "$character" "$@" \
      >"$out.rank$r.out" 2>"$out.rank$r.log" &
    pids+=($!)
  done
  for r in "${pids[@]}"; do wait "$r" || rc=1; done
  return $rc
}

"$fxr" train --data d.h5 --config acc.yaml --out acc --epochs 2 --character "$character" >acc.out 2>acc.log \
  || { cat acc.log; fail "one process, accumulate 2"; }
ranks 2 ranks.yaml two --epochs 2 || { cat two.rank*.log; fail "two ranks"; }
for f in best.pt last.pt metrics.json per_target.csv split.json; do
  cmp -s acc/$f two/$f || fail "two ranks and one process accumulating two parts differ in $f"
done
grep -q "test split" two.rank0.out || fail "rank 0 prints no summary"
[ -s two.rank1.out ] && fail "rank 1 printed a summary"
grep -q "2 ranks meet at 127.0.0.1" two.rank0.log || fail "rank 0 does not say where the ranks meet"
# The issue's bar, measured on the parameters (bytes equal is 0), and the
# same optimisation as one batch of 64 (another float order: not bitwise).
"$fxr" train --data d.h5 --config whole.yaml --out whole --epochs 2 --character "$character" >/dev/null 2>&1 \
  || fail "one process, batch 64"
/usr/bin/python3 - <<'PY' || fail "parameters or metrics"
import json, torch
def params(run):
    return {k: v for k, v in torch.jit.load(f"{run}/last.pt").named_parameters()}
a, b, w = params("two"), params("acc"), params("whole")
diff = max((a[k] - b[k]).abs().max().item() for k in a)
assert diff <= 1e-5, diff
m2, mw = json.load(open("two/metrics.json")), json.load(open("whole/metrics.json"))
assert abs(m2["mse_all"] - mw["mse_all"]) < 1e-3 * mw["mse_all"], (m2["mse_all"], mw["mse_all"])
meta = json.load(open("two/model.json"))
assert meta["parts"] == 2 and "parts" not in json.load(open("whole/model.json")), meta.get("parts")
log2 = [l.split(",")[:7] for l in open("two/log.csv")]
logacc = [l.split(",")[:7] for l in open("acc/log.csv")]
assert log2 == logacc, (log2, logacc)
print("ok: 2 ranks == 1 process accumulating 2 parts: max |param diff|", diff,
      "; vs one batch of 64:", max((a[k] - w[k]).abs().max().item() for k in a),
      "test mse", m2["mse_all"], mw["mse_all"])
PY

# Resume: ranks -> one process, and one process -> ranks, to the same bytes.
ranks 2 ranks.yaml r2p --epochs 1 || fail "two ranks, one epoch"
"$fxr" train --data d.h5 --config acc.yaml --out r2p --epochs 2 --character "$character" --resume >/dev/null 2>&1 \
  || fail "resume a 2-rank run on one process"
cmp -s r2p/last.pt acc/last.pt || fail "2 ranks then 1 process differs from the whole run"
"$fxr" train --data d.h5 --config acc.yaml --out p2r --epochs 1 --character "$character" >/dev/null 2>&1 || fail "acc 1 epoch"
ranks 2 ranks.yaml p2r --epochs 2 --resume || { cat p2r.rank*.log; fail "resume on two ranks"; }
cmp -s p2r/last.pt acc/last.pt && cmp -s p2r/best.pt acc/best.pt || fail "1 process then 2 ranks differs from the whole run"
echo "ok: --resume across ranks and one process gives the same bytes"
expect_error "resume with another step" "was trained with steps of 2 part(s)" "" \
  "$fxr" train --data d.h5 --config ranks.yaml --out acc --epochs 3 --resume

# Bad input and failures: one line each.
expect_error "no rendezvous" "no rendezvous: set MASTER_ADDR, MASTER_PORT, RANK and WORLD_SIZE" nx \
  env -u RANK -u WORLD_SIZE -u SLURM_PROCID "$fxr" train --distributed --data d.h5 --config ranks.yaml --out nx
expect_error "half a rendezvous" "MASTER_ADDR, MASTER_PORT not set" nx \
  env RANK=0 WORLD_SIZE=2 "$fxr" train --distributed --data d.h5 --config ranks.yaml --out nx
expect_error "accumulate with ranks" "accumulate: 2 with --distributed" nx \
  env MASTER_ADDR=127.0.0.1 MASTER_PORT=1 RANK=0 WORLD_SIZE=1 "$fxr" train --distributed --data d.h5 --config acc.yaml --out nx
expect_error "a rank that never comes" "rank 0 of 2: did not meet the other ranks at 127.0.0.1" nx \
  env MASTER_ADDR=127.0.0.1 MASTER_PORT=$((port + 500)) RANK=0 WORLD_SIZE=2 \
  "$fxr" train --distributed --timeout 2 --data d.h5 --config ranks.yaml --out nx
# Rank 0 refuses a run directory that holds a run; rank 1 says why.
ranks 2 ranks.yaml two --epochs 2 && fail "two ranks into a finished run without --resume"
grep -q "already holds a run" two.rank0.log || fail "rank 0: $(cat two.rank0.log)"
grep -q "rank 1 of 2: rank 0 refused the run: two already holds a run" two.rank1.log || fail "rank 1: $(cat two.rank1.log)"
# A rank killed mid-run ends the other with one line; the run stays resumable.
port=$((port + 1))
for r in 0 1; do
  MASTER_ADDR=127.0.0.1 MASTER_PORT=$port WORLD_SIZE=2 RANK=$r \
    "$fxr" train --distributed --data d.h5 --config ranks.yaml --out dead --character "$character" --epochs 400 \
    >dead.rank$r.out 2>dead.rank$r.log &
  pid[$r]=$!
done
for _ in $(seq 300); do grep -q "epoch 1/400: loss" dead.rank0.log 2>/dev/null && break; sleep 0.1; done
kill -9 "${pid[1]}"
start=$(date +%s)
wait "${pid[0]}" && fail "a run with a dead rank exited 0"
[ $(($(date +%s) - start)) -le 20 ] || fail "the surviving rank took more than 20 s to end"
err=$(grep -v '^\[' dead.rank0.log | grep -v "epoch .*%" | grep .)
[ "$(printf '%s\n' "$err" | grep -c .)" -eq 1 ] || fail "dead rank: expected one line, got: $err"
case "$err" in *"rank 0 of 2: lost contact with the other ranks"*) ;; *) fail "dead rank: '$err'" ;; esac
/usr/bin/python3 -c "import json; m = json.load(open('dead/model.json')); assert m['epochs_done'] >= 1" \
  || fail "the dead run's model.json"
echo "ok: a dead rank -> $err"
echo "PASS"
