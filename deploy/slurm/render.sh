#!/usr/bin/env bash
# Renders a scene on a Slurm cluster as N tiles (a job array) and assembles them in a job that
# runs only when every tile succeeded (--dependency=afterok). Prints the two job ids.
# Usage: deploy/slurm/render.sh SCENE OUT.png N OUTDIR [gpurt render flags...]
#   SCENE "" is the built-in showcase; OUTDIR holds the tiles and the logs; GPURT names the
#   binary (default: gpurt on PATH); SBATCH_FLAGS adds sbatch options (partition, GPUs, time).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
scene="$1"
out="$2"
n="$3"
outdir="$4"
shift 4
mkdir -p "$outdir/logs"
gpurt="${GPURT:-gpurt}"
# shellcheck disable=SC2086 # SBATCH_FLAGS is a list of options
tiles=$(sbatch --parsable ${SBATCH_FLAGS:-} --array="0-$((n - 1))" --export=ALL \
  -o "$outdir/logs/tile_%A_%a.out" "$here/tiles.sbatch" "$scene" "$outdir" "$@")
tiles="${tiles%%;*}"
# The tile names are fixed by the array (tile-0000.png ...), so the assembly lists them itself.
list=$(for ((k = 0; k < n; k++)); do printf '%q ' "$outdir/tile-$(printf %04d "$k").png"; done)
# shellcheck disable=SC2086
asm=$(sbatch --parsable ${SBATCH_FLAGS:-} --dependency="afterok:$tiles" --kill-on-invalid-dep=yes \
  --job-name=gpurt-assemble --export=ALL -o "$outdir/logs/assemble_%j.out" \
  --wrap "$(printf '%q' "$gpurt") assemble $(printf '%q' "$out") $list")
echo "$tiles ${asm%%;*}"
