#!/usr/bin/env bash
# Submits a handsplat batch manifest as a SLURM job array, one task per sequence (handsplat_array.sbatch),
# with one log per task in ROOT/logs/<job>_<task>.log. docs/batch.md has the whole workflow.
#   tools/slurm/submit.sh MANIFEST ROOT [--gpu] [--unfinished] [--max-running K] [--dry-run] [-- SBATCH_OPTIONS...]
#     --gpu          one GPU per task (--gres=gpu:1)
#     --unfinished   only the entries whose ROOT/<name>/status.json is not "done" (a resubmission)
#     --max-running  at most K tasks at once (--array=...%K)
#     --dry-run      print the sbatch command instead of running it
# Everything after -- goes to sbatch (--time, --partition, --account, --cpus-per-task, --wait, ...).
# handsplat itself: $HANDSPLAT_BIN, else build/handsplat of this checkout, else handsplat on PATH.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"

usage() {
  sed -n '3,10p' "$0" | sed 's/^# \{0,1\}//' >&2
  exit 2
}
[ $# -ge 2 ] || usage
manifest="$(realpath "$1")"
root="$(realpath -m "$2")"
shift 2
gpu=0 unfinished=0 dry=0 max_running=""
while [ $# -gt 0 ]; do
  case "$1" in
    --gpu) gpu=1 ;;
    --unfinished) unfinished=1 ;;
    --dry-run) dry=1 ;;
    --max-running) max_running="${2:?--max-running needs a number}"; shift ;;
    --) shift; break ;;
    *) echo "submit.sh: unknown option '$1'" >&2; usage ;;
  esac
  shift
done

bin="${HANDSPLAT_BIN:-}"
if [ -z "$bin" ]; then
  if [ -x "$here/../../build/handsplat" ]; then bin="$(realpath "$here/../../build/handsplat")"; else bin="$(command -v handsplat || true)"; fi
fi
[ -n "$bin" ] || { echo "submit.sh: handsplat not found: build it, or set HANDSPLAT_BIN" >&2; exit 2; }

# index<TAB>name<TAB>state per entry; the manifest is checked here, before anything is queued.
entries="$(env -u SLURM_ARRAY_TASK_ID "$bin" batch "$manifest" --out "$root" --list)"
indices="$(awk -F '\t' -v only="$unfinished" '!(only == 1 && $3 == "done") {print $1}' <<<"$entries")"
if [ -z "$indices" ]; then
  echo "submit.sh: every sequence of $manifest is done in $root; nothing to submit"
  exit 0
fi
# 0 1 2 5 7 8 -> 0-2,5,7-8
spec="$(awk 'NR == 1 {s = $1; p = $1; next}
             $1 == p + 1 {p = $1; next}
             {out = out (out ? "," : "") (s == p ? s : s "-" p); s = $1; p = $1}
             END {print out (out ? "," : "") (s == p ? s : s "-" p)}' <<<"$indices")"
[ -n "$max_running" ] && spec="$spec%$max_running"

mkdir -p "$root/logs"
cmd=(sbatch --array="$spec" --output="$root/logs/%A_%a.log" --export="ALL,HANDSPLAT_BIN=$bin")
[ "$gpu" = 1 ] && cmd+=(--gres=gpu:1)
cmd+=("$@" "$here/handsplat_array.sbatch" "$manifest" "$root")
echo "submit.sh: $(wc -l <<<"$indices") of $(wc -l <<<"$entries") sequences: ${cmd[*]}"
[ "$dry" = 1 ] && exit 0
exec "${cmd[@]}"
