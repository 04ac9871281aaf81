#!/usr/bin/env bash
# One task of a SLURM job array over a handsplat batch manifest: entry $SLURM_ARRAY_TASK_ID (0-based) of
# MANIFEST into ROOT/<name>/ with `handsplat batch` (docs/batch.md). submit.sh sizes the array, names the
# per-task logs (ROOT/logs/<job>_<task>.log) and asks for a GPU with --gpu. Usable by hand too:
#   sbatch --array=0-9 --gres=gpu:1 --output=ROOT/logs/%A_%a.log tools/slurm/handsplat_array.sbatch MANIFEST ROOT
# Device: SLURM hides the GPUs it did not grant through CUDA_VISIBLE_DEVICES / ROCR_VISIBLE_DEVICES /
# GPU_DEVICE_ORDINAL, which NVIDIA's and AMD's OpenCL drivers honour, so handsplat's default choice (the
# first GPU) is the granted one. HANDSPLAT_DEVICE, when set, wins; HANDSPLAT_GPU_PLATFORM=P picks P:<first
# of SLURM_JOB_GPUS> for a driver that lists every GPU of the node. A task granted a GPU refuses to train
# on anything else unless HANDSPLAT_REQUIRE_GPU=0 (days on a CPU are worse than a failed task).
# SIGTERM 5 minutes before the time limit (to this script, which exec turns into handsplat): the running
# sequence saves its checkpoints, and a resubmission (submit.sh --unfinished) continues from them.
#SBATCH --job-name=handsplat
#SBATCH --signal=B:TERM@300
set -euo pipefail

if [ $# -lt 2 ]; then
  echo "usage: sbatch --array=... handsplat_array.sbatch MANIFEST ROOT [handsplat batch options...]" >&2
  exit 2
fi
manifest="$1"
root="$2"
shift 2
if [ -z "${SLURM_ARRAY_TASK_ID:-}" ]; then
  echo "handsplat_array.sbatch: SLURM_ARRAY_TASK_ID is not set: submit it as a job array (--array=...)" >&2
  exit 2
fi
bin="${HANDSPLAT_BIN:-handsplat}"
if ! command -v "$bin" >/dev/null 2>&1; then
  echo "handsplat_array.sbatch: '$bin' not found: set HANDSPLAT_BIN or put handsplat on PATH" >&2
  exit 2
fi

echo "handsplat task ${SLURM_ARRAY_JOB_ID:-?}_${SLURM_ARRAY_TASK_ID} on $(hostname) at $(date -u +%FT%TZ): entry ${SLURM_ARRAY_TASK_ID} of $manifest -> $root"
granted="${SLURM_JOB_GPUS:-${CUDA_VISIBLE_DEVICES:-}}"
echo "granted GPUs: ${granted:-none} (SLURM_JOB_GPUS=${SLURM_JOB_GPUS:-} CUDA_VISIBLE_DEVICES=${CUDA_VISIBLE_DEVICES:-} GPU_DEVICE_ORDINAL=${GPU_DEVICE_ORDINAL:-})"
if [ -z "${HANDSPLAT_DEVICE:-}" ] && [ -n "${HANDSPLAT_GPU_PLATFORM:-}" ] && [ -n "$granted" ]; then
  export HANDSPLAT_DEVICE="${HANDSPLAT_GPU_PLATFORM}:${granted%%,*}"
fi
echo "HANDSPLAT_DEVICE=${HANDSPLAT_DEVICE:-} (empty: the first GPU, else the first CPU)"
if ! devices="$("$bin" devices 2>&1)"; then
  echo "$devices"
  echo "handsplat_array.sbatch: no usable OpenCL device on $(hostname)" >&2
  exit 3
fi
echo "$devices"
selected="$(sed -n 's/^Selected: //p' <<<"$devices")"
require_gpu="${HANDSPLAT_REQUIRE_GPU:-}"
[ -z "$require_gpu" ] && { [ -n "$granted" ] && require_gpu=1 || require_gpu=0; }
if [ "$require_gpu" = 1 ] && [[ "$selected" != *"[GPU]" ]]; then
  echo "handsplat_array.sbatch: granted GPU(s) '$granted' but the chosen device is '$selected', not a GPU;" \
    "set HANDSPLAT_DEVICE (or HANDSPLAT_GPU_PLATFORM), or HANDSPLAT_REQUIRE_GPU=0 to run there anyway" >&2
  exit 3
fi
exec "$bin" batch "$manifest" --out "$root" --index "$SLURM_ARRAY_TASK_ID" "$@"
