#!/usr/bin/env bash
# One frame of an ooc archive as a Slurm job array: array task I renders `ooc-shade render --shard
# I/N` into a shared parts folder, and a merge job that depends on the whole array (afterok)
# sums the parts with `ooc-shade merge`. Only ooc-shade is needed on the nodes; the archive, the
# parts folder and the output must be on a file system they all mount (docs/cluster.md).
#
#   ooc-slurm.sh submit ARCHIVE -n N -o OUT.exr [--view NAME] [--parts DIR] [--ooc-shade PATH]
#                [--sbatch "ARGS"] [--merge-sbatch "ARGS"] [-- RENDER FLAGS...]
#
# --sbatch ARGS go to the array job (e.g. "--gres=gpu:1 --time=1:00:00 --partition=gpu"; by
# default each task asks for nothing beyond the cluster's defaults), --merge-sbatch ARGS to the
# merge job. Array tasks are submitted with --requeue, so Slurm runs a task again on another
# node when its node fails; a task whose render fails leaves the merge job never to run
# (afterok), and `sacct -j JOB` names it. Prints the two job ids.
#
# The array tasks and the merge job run this script again as `ooc-slurm.sh shard` and
# `ooc-slurm.sh merge`, with the settings in OOC_SLURM_* variables (sbatch exports the
# submitting shell's environment).
set -euo pipefail

usage() { sed -n '2,19p' "$0" | sed 's/^# \{0,1\}//'; }

submit() {
  local archive="" count="" output="" view="main" parts="" shade="ooc-shade" sbatch_args="" merge_args=""
  [[ $# -gt 0 ]] || { usage >&2; exit 1; }
  archive=$1; shift
  while [[ $# -gt 0 ]]; do
    case $1 in
      -n|--shards) count=$2; shift 2 ;;
      -o|--output) output=$2; shift 2 ;;
      --view) view=$2; shift 2 ;;
      --parts) parts=$2; shift 2 ;;
      --ooc-shade) shade=$2; shift 2 ;;
      --sbatch) sbatch_args=$2; shift 2 ;;
      --merge-sbatch) merge_args=$2; shift 2 ;;
      --) shift; break ;;
      -h|--help) usage; exit 0 ;;
      *) echo "ooc-slurm.sh: unknown argument $1" >&2; exit 1 ;;
    esac
  done
  if [[ -z $count || -z $output ]] || ! [[ $count =~ ^[1-9][0-9]*$ ]]; then
    echo "ooc-slurm.sh: submit needs ARCHIVE, -n N (a positive count) and -o OUT.exr" >&2
    exit 1
  fi
  [[ -f $archive ]] || { echo "ooc-slurm.sh: $archive: no such archive" >&2; exit 2; }
  [[ -n $parts ]] || parts="${output%.exr}.parts"
  mkdir -p "$parts"
  export OOC_SLURM_ARCHIVE=$archive OOC_SLURM_COUNT=$count OOC_SLURM_OUTPUT=$output OOC_SLURM_VIEW=$view
  export OOC_SLURM_PARTS=$parts OOC_SLURM_SHADE=$shade
  OOC_SLURM_FLAGS=$(printf '%q ' "$@")
  export OOC_SLURM_FLAGS
  local self array merge
  self=$(readlink -f "$0")
  # shellcheck disable=SC2086  # the sbatch arguments are a list the user wrote
  array=$(sbatch --parsable --requeue --array="1-$count" --job-name=ooc-shard --output="$parts/shard-%a.log" \
    $sbatch_args "$self" shard)
  array=${array%%;*}
  # shellcheck disable=SC2086
  merge=$(sbatch --parsable --dependency="afterok:$array" --kill-on-invalid-dep=yes --job-name=ooc-merge \
    --output="$parts/merge.log" $merge_args "$self" merge)
  merge=${merge%%;*}
  echo "array $array ($count shards of view $view), merge $merge -> $output"
}

shard() {
  local i=${SLURM_ARRAY_TASK_ID:?not an array task} n=$OOC_SLURM_COUNT part
  part="$OOC_SLURM_PARTS/shard-$i-of-$n"
  eval "flags=($OOC_SLURM_FLAGS)"
  # shellcheck disable=SC2154  # flags is set by the eval
  exec "$OOC_SLURM_SHADE" render "$OOC_SLURM_ARCHIVE" --view "$OOC_SLURM_VIEW" --shard "$i/$n" \
    -o "$part.exr" --stats "$part.json" "${flags[@]}"
}

merge() {
  local n=$OOC_SLURM_COUNT parts=() i
  for ((i = 1; i <= n; i++)); do parts+=("$OOC_SLURM_PARTS/shard-$i-of-$n.exr"); done
  exec "$OOC_SLURM_SHADE" merge "${parts[@]}" -o "$OOC_SLURM_OUTPUT" --stats "${OOC_SLURM_OUTPUT%.exr}.stats.json"
}

case ${1:-} in
  submit) shift; submit "$@" ;;
  shard) shard ;;
  merge) merge ;;
  -h|--help|"") usage ;;
  *) echo "ooc-slurm.sh: unknown mode $1 (submit, shard or merge)" >&2; exit 1 ;;
esac
