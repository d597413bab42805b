#!/usr/bin/env bash
# A real one-node Slurm cluster (scripts/slurm/local_cluster.sh: munge,
# slurmctld and slurmd on localhost, everything in WORKDIR/cluster): the
# datagen job array and its merge against one single-machine run (byte for
# byte), a failed task resubmitted alone, a shard of another seed refused by
# the merge, and a 2-task training through srun against one process taking
# the same steps. No daemon is left running.
# Usage: slurm_cluster.sh FXR CHARACTER WORKDIR CONFIGS_DIR SCRIPTS_DIR
set -u
fxr=$(readlink -f "$1") character=$(readlink -f "$2") work=$3 configs=$(readlink -f "$4") scripts=$(readlink -f "$5")
rm -rf "$work" && mkdir -p "$work"
work=$(readlink -f "$work")
source "$(dirname "$0")/cli_lib.sh"
cd "$work" || fail "cd $work"

cluster=$work/cluster
trap '"$scripts/slurm/local_cluster.sh" stop "$cluster"' EXIT
SLURM_CONF=$("$scripts/slurm/local_cluster.sh" start "$cluster") || fail "the local cluster did not start"
export SLURM_CONF FXR=$fxr
unset SLURM_JOB_ID SLURM_ARRAY_TASK_ID SLURM_PROCID

# wait_jobs: until the queue is empty (at most 5 min).
wait_jobs() {
  for _ in $(seq 1500); do
    [ -z "$(squeue -h -o %i)" ] && return 0
    sleep 0.2
  done
  squeue
  fail "jobs still queued after 5 min"
}

fast_datagen_config fast.yaml
gen=(--config fast.yaml --character "$character" --count 1200 --seed 7)
gen8=(--config fast.yaml --character "$character" --count 1200 --seed 8)
"$fxr" datagen "${gen[@]}" -o single.h5 2>/dev/null || fail "single-machine datagen"

# The array and its merge: the same bytes as the single run.
bash "$scripts/slurm/datagen.sbatch" 2 array.h5 "${gen[@]}" >submit.out || fail "submit the datagen array"
wait_jobs
cmp -s single.h5 array.h5 || fail "the merged array differs from the single run ($(cat fxr-datagen-*.out))"
ls array.h5.shard-* 2>/dev/null && fail "the merge left its shard files"
echo "ok: datagen array of 2 + merge == one run ($(cat submit.out))"

# A task that fails: its merge never runs; resubmitted alone, it resumes and
# a new merge completes the dataset.
cat > flaky.sh <<SH
#!/usr/bin/env bash
[ "\${SLURM_ARRAY_TASK_ID:-}" = 1 ] && { echo "flaky: task 1 fails" >&2; exit 1; }
exec "$fxr" "\$@"
SH
chmod +x flaky.sh
FXR=$work/flaky.sh bash "$scripts/slurm/datagen.sbatch" 2 retry.h5 "${gen[@]}" >/dev/null || fail "submit the flaky array"
wait_jobs
[ -e retry.h5 ] && fail "a merge ran although task 1 failed"
[ -f retry.h5.shard-0-of-2.h5 ] || fail "task 0's shard is missing"
FXR_ONLY=1 bash "$scripts/slurm/datagen.sbatch" 2 retry.h5 "${gen[@]}" >resubmit.out || fail "resubmit task 1"
grep -q "tasks 1 of 2" resubmit.out || fail "resubmission: $(cat resubmit.out)"
wait_jobs
cmp -s single.h5 retry.h5 || fail "the resubmitted task's dataset differs from the single run"
echo "ok: a failed task resubmitted alone completes the same dataset"

# A shard of another seed: the merge job refuses it and writes nothing.
FXR=$work/flaky.sh bash "$scripts/slurm/datagen.sbatch" 2 mixed.h5 "${gen[@]}" >/dev/null || fail "submit"
wait_jobs
FXR_ONLY=1 bash "$scripts/slurm/datagen.sbatch" 2 mixed.h5 "${gen8[@]}" >resubmit2.out || fail "resubmit"
wait_jobs
merge_log=$(ls -t fxr-datagen-merge-*.out | head -1)
grep -q "fxr: error: datagen merge: mixed.h5.shard-1-of-2.h5 comes from another run" "$merge_log" || fail "the merge of mixed seeds: $(cat "$merge_log")"
[ -e mixed.h5 ] && fail "the merge of mixed seeds wrote mixed.h5"
echo "ok: merge refuses a shard of another seed: $(grep 'fxr: error' "$merge_log")"

# Training: 2 srun tasks == one process accumulating the same two parts.
printf 'regions: %s/regions.yaml\nlr_schedule: step\nbatch: 32\n' "$configs" > ranks.yaml
printf 'regions: %s/regions.yaml\nlr_schedule: step\nbatch: 32\naccumulate: 2\n' "$configs" > acc.yaml
job=$(sbatch --parsable --ntasks=2 "$scripts/slurm/train.sbatch" --data single.h5 --config ranks.yaml --out slurm_run \
  --epochs 2 --character "$character") || fail "submit the training"
"$fxr" train --data single.h5 --config acc.yaml --out acc --epochs 2 --character "$character" >/dev/null 2>&1 \
  || fail "one-process training"
wait_jobs
grep -q "2 ranks meet at" "fxr-train-$job.out" || fail "the training job: $(cat "fxr-train-$job.out")"
for f in best.pt last.pt metrics.json; do
  cmp -s acc/$f slurm_run/$f || fail "2 srun tasks and one process differ in $f ($(tail -3 "fxr-train-$job.out"))"
done
echo "ok: 2-task srun training == one process (best.pt, last.pt, metrics.json)"

"$scripts/slurm/local_cluster.sh" stop "$cluster"
trap - EXIT
if pgrep -f -- "$cluster" >/dev/null; then fail "daemons left running: $(pgrep -af -- "$cluster")"; fi
echo "PASS"
