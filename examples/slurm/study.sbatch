#!/bin/bash
# A study as a Slurm job array: one task per shard, then one job that merges them.
#
#   sbatch --array=1-16 examples/slurm/study.sbatch studies/mrr1.toml
#   # when the array has finished (or: sbatch --dependency=afterok:JOBID ...):
#   mrrcal report --study studies/mrr1.toml --runs 'shards/shard-*.csv' --no-timing --out report.md
#
# Every task runs the same command with its own K of N (SLURM_ARRAY_TASK_ID of
# SLURM_ARRAY_TASK_COUNT); the shards are deterministic slices of the study's jobs,
# so a failed task is rerun alone (sbatch --array=7 ...). Give `report` the same
# study options as the shards (--trials, --solvers, --opt, ... if any).
#SBATCH --job-name=mrrcal-study
#SBATCH --cpus-per-task=4
#SBATCH --time=02:00:00
#SBATCH --output=shards/slurm-%A_%a.out
set -euo pipefail
study=${1:?usage: sbatch --array=1-N study.sbatch STUDY.toml}
mkdir -p shards
mrrcal compare --study "$study" \
    --shard "${SLURM_ARRAY_TASK_ID}/${SLURM_ARRAY_TASK_COUNT}" \
    --threads "${SLURM_CPUS_PER_TASK:-1}" \
    --out-runs "shards/shard-${SLURM_ARRAY_TASK_ID}.csv"
