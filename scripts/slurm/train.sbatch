#!/usr/bin/env bash
# fxr train, data-parallel over Slurm tasks: srun starts one rank per task;
# they meet at the job's first node (port 20000 + job id % 20000, or
# MASTER_ADDR / MASTER_PORT when set) and sum their gradients every step with
# Gloo over TCP. Rank 0 writes the run directory; the dataset and --out must
# be on a filesystem every node sees. The global batch is the config's batch
# x the tasks: one process takes the same steps with `accumulate: TASKS`.
#
#   sbatch [--ntasks=N] scripts/slurm/train.sbatch --data D.h5 --out RUN [fxr train options]
#
# --resume continues a run on the same number of tasks. Run from the folder
# the paths are relative to. The binary: $FXR, else fxr on PATH (sbatch
# passes the submitting shell's environment to the job).
#
#SBATCH --job-name=fxr-train
#SBATCH --ntasks=2
#SBATCH --cpus-per-task=1
#SBATCH --mem-per-cpu=3G
#SBATCH --output=fxr-train-%j.out
set -euo pipefail
[ -n "${SLURM_JOB_ID:-}" ] || { echo "train.sbatch: submit it with sbatch" >&2; exit 2; }
FXR=${FXR:-$(command -v fxr)} || { echo "train.sbatch: no fxr on PATH (set FXR)" >&2; exit 1; }
exec srun "$FXR" train --distributed "$@"
