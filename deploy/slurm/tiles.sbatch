#!/usr/bin/env bash
# One task of a gpurt tile array: task k of N renders tile k/N of the scene into OUTDIR/tile-k.png
# (skipped when a tile with the same stamp is already there, so a re-submitted array renders only
# what is missing). Submitted by deploy/slurm/render.sh; by hand:
#   sbatch --array=0-7 deploy/slurm/tiles.sbatch SCENE OUTDIR [gpurt render flags...]
# SCENE "" renders the built-in showcase. GPURT names the gpurt binary (default: gpurt on PATH).
# Exit codes (gpurt's): 0 done, 2 bad input (do not retry), 1 runtime failure (retry: scontrol
# requeue), 143 stopped by SIGTERM (preemption or time limit; no partial file is left).
#SBATCH --job-name=gpurt-tiles
#SBATCH --cpus-per-task=1
set -euo pipefail
scene="$1"
outdir="$2"
shift 2
k="${SLURM_ARRAY_TASK_ID:?run as an array task}"
n="${SLURM_ARRAY_TASK_COUNT:?run as an array task}"
# With one GPU per task on a node, pick the task's own: Vulkan ignores CUDA_VISIBLE_DEVICES.
adapter=()
if [ -n "${GPURT_ADAPTER_PER_TASK:-}" ] && [ -n "${SLURM_LOCALID:-}" ]; then
  adapter=(--adapter "$SLURM_LOCALID")
fi
exec "${GPURT:-gpurt}" render ${scene:+"$scene"} --tile "$k/$n" --skip-existing --progress jsonl \
  "${adapter[@]}" -o "$outdir/tile-$(printf %04d "$k").png" "$@"
