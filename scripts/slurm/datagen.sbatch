#!/usr/bin/env bash
# fxr datagen as a Slurm job array of TASKS shards, and a merge job that runs
# once every shard has succeeded (--dependency=afterok). The merged dataset
# equals one single-machine run byte for byte (sample i depends only on the
# seed and i).
#
#   bash scripts/slurm/datagen.sbatch TASKS OUT.h5 [fxr datagen options]
#       submits the array (tasks 0..TASKS-1) and the merge; prints both job ids
#   FXR_ONLY=K bash scripts/slurm/datagen.sbatch TASKS OUT.h5 [same options]
#       resubmits task K alone (it resumes from its .parts folder) and a new
#       merge after it: for a task that failed (its merge then never runs)
#
# Run it with bash from the folder the paths are relative to; Slurm runs it
# again as each task and as the merge. sbatch options on the command line
# (FXR_SBATCH="--partition=cpu --time=2:00:00") override the lines below.
# The binary: $FXR, else fxr on PATH, else this checkout's build/cli/fxr.
#
#SBATCH --job-name=fxr-datagen
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=2
#SBATCH --mem-per-cpu=2G
#SBATCH --output=fxr-datagen-%A_%a.out
set -euo pipefail

tasks=${1:?usage: datagen.sbatch TASKS OUT.h5 [fxr datagen options]}
out=${2:?usage: datagen.sbatch TASKS OUT.h5 [fxr datagen options]}
shift 2
[[ $tasks =~ ^[1-9][0-9]*$ ]] || { echo "datagen.sbatch: TASKS '$tasks' is not a positive whole number" >&2; exit 2; }
shard_file() { echo "$out.shard-$1-of-$tasks.h5"; }

if [ -z "${SLURM_JOB_ID:-}" ]; then
  # Submitting. Slurm copies the script, so name this file for the jobs.
  self=$(readlink -f "${BASH_SOURCE[0]}")
  if [ -z "${FXR:-}" ]; then
    FXR=$(command -v fxr || echo "$(dirname "$self")/../../build/cli/fxr")
  fi
  [ -x "$FXR" ] || { echo "datagen.sbatch: no fxr binary at $FXR (set FXR)" >&2; exit 1; }
  export FXR
  array="0-$((tasks - 1))"
  if [ -n "${FXR_ONLY:-}" ]; then
    [[ $FXR_ONLY =~ ^[0-9]+$ ]] && [ "$FXR_ONLY" -lt "$tasks" ] \
      || { echo "datagen.sbatch: FXR_ONLY=$FXR_ONLY is not a task in 0..$((tasks - 1))" >&2; exit 2; }
    array=$FXR_ONLY
  fi
  # shellcheck disable=SC2086  # FXR_SBATCH is a list of options
  job=$(sbatch --parsable ${FXR_SBATCH:-} --array="$array" --export=ALL,FXR_STAGE=shard "$self" "$tasks" "$out" "$@")
  merge=$(sbatch --parsable ${FXR_SBATCH:-} --job-name=fxr-datagen-merge --dependency=afterok:"${job%%;*}" \
    --kill-on-invalid-dep=yes --output=fxr-datagen-merge-%j.out --export=ALL,FXR_STAGE=merge "$self" "$tasks" "$out" "$@")
  echo "datagen array $job (tasks $array of $tasks), merge $merge into $out"
  exit 0
fi

case ${FXR_STAGE:-} in
shard)
  k=${SLURM_ARRAY_TASK_ID:?datagen.sbatch: a shard task needs SLURM_ARRAY_TASK_ID (submit with bash, not sbatch)}
  # --resume: a resubmitted task continues from the part files it left.
  exec "$FXR" datagen "$@" --shard "$k/$tasks" --resume --threads "${SLURM_CPUS_PER_TASK:-1}" -o "$(shard_file "$k")"
  ;;
merge)
  files=()
  for ((k = 0; k < tasks; ++k)); do
    f=$(shard_file "$k")
    [ -f "$f" ] || { echo "datagen.sbatch: $f is missing: resubmit it with FXR_ONLY=$k" >&2; exit 1; }
    files+=("$f")
  done
  "$FXR" datagen merge -o "$out" "${files[@]}"
  rm -f "${files[@]}"
  ;;
*)
  echo "datagen.sbatch: FXR_STAGE '${FXR_STAGE:-}' is not shard or merge (submit with bash, not sbatch)" >&2
  exit 2
  ;;
esac
