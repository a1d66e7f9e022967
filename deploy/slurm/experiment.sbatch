#!/bin/bash
# One shard of `skyisles experiment` per task of a Slurm job array, every shard
# writing into the same output folder on a file system all nodes share:
#
#   job=$(sbatch --parsable deploy/slurm/experiment.sbatch)
#   sbatch --dependency=afterany:$job --wrap \
#       "skyisles experiment deploy/experiments/all.toml --profile quick --out results/quick --no-run"
#
# skyisles takes its shard from SLURM_ARRAY_TASK_ID less SLURM_ARRAY_TASK_MIN, over
# SLURM_ARRAY_TASK_STEP, of SLURM_ARRAY_TASK_COUNT shards, so any range works
# (--array=0-7, 1-8, 0-14:2, 0-7%4); a list such as --array=1,4,9 is refused. A
# resubmitted array skips the runs already finished; the second job (the merge)
# writes the tables, figures and REPORT.md and names the runs that are missing.
#
# Settings (environment, e.g. sbatch --export=ALL,PROFILE=full): SKYISLES (the
# binary, default skyisles on PATH), EXPERIMENTS (files, space-separated; default
# deploy/experiments/all.toml), PROFILE (quick), OUT (results/$PROFILE), JOBS (cores
# per shard; default the task's --cpus-per-task). Relative paths are from the folder
# sbatch was called in.
#
#SBATCH --job-name=skyisles-experiment
#SBATCH --array=0-7
#SBATCH --cpus-per-task=4
#SBATCH --mem-per-cpu=1G
#SBATCH --time=04:00:00
#SBATCH --output=skyisles-experiment-%A_%a.log

set -euo pipefail

skyisles=${SKYISLES:-skyisles}
profile=${PROFILE:-quick}
out=${OUT:-results/$profile}
jobs=${JOBS:-${SLURM_CPUS_PER_TASK:-1}}
read -r -a files <<< "${EXPERIMENTS:-deploy/experiments/all.toml}"

exec "$skyisles" experiment "${files[@]}" --profile "$profile" --out "$out" --jobs "$jobs"
