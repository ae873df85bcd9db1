#!/usr/bin/env bash
# Indexes folders of meshes into one Inspire library on a Slurm cluster: a job array of N
# tasks, task K running `inspire index FOLDERS --shard K/N --library WORKDIR/shard-K-of-N.inspire`,
# then a merge job (--dependency=afterok on the whole array) running
# `inspire library merge WORKDIR/shard-*-of-N.inspire --library OUT --replace`.
#
#   scripts/slurm/index_array.sh --shards N --library OUT.inspire [options] FOLDER... [-- INDEX-FLAGS...]
#
#   --shards N        number of array tasks (sbatch --array=0-(N-1))
#   --library OUT     the merged library to write
#   --workdir DIR     where the shard libraries and job logs go (default: OUT.shards beside OUT);
#                     must be on a file system every node sees, as must the folders and OUT
#   --inspire PATH    the inspire binary on the nodes (default: build/inspire of this checkout
#                     when it exists, else `inspire` on PATH)
#   --threads J       worker threads per task (default: the task's --cpus-per-task, else all)
#   --sbatch "ARGS"   more sbatch options for both jobs (e.g. "--partition=cpu --time=4:00:00")
#   --cpus-per-task C cores per array task (default 1)
#   --wait            wait for the merge job to end; exit with its exit code
#   -- INDEX-FLAGS    passed to every `inspire index` (e.g. --samples 3000)
#
# Prints the two job ids ("array JOBID", "merge JOBID"). A task reruns safely (unchanged files
# are skipped by hash), and so does the whole script: the shards stay put, since a file's shard
# is a hash of its absolute path (library/shard.h).
set -euo pipefail

usage() { sed -n '2,24p' "$0" | sed 's/^# \{0,1\}//'; exit "${1:-2}"; }
die() { echo "index_array.sh: $*" >&2; exit 2; }

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
shards="" library="" workdir="" inspire="" threads="" extra_sbatch="" cpus=1 wait=0
inputs=() index_flags=()
while [ $# -gt 0 ]; do
  case "$1" in
    --shards) shards=${2:?}; shift 2 ;;
    --library) library=${2:?}; shift 2 ;;
    --workdir) workdir=${2:?}; shift 2 ;;
    --inspire) inspire=${2:?}; shift 2 ;;
    --threads) threads=${2:?}; shift 2 ;;
    --sbatch) extra_sbatch=${2:?}; shift 2 ;;
    --cpus-per-task) cpus=${2:?}; shift 2 ;;
    --wait) wait=1; shift ;;
    -h|--help) usage 0 ;;
    --) shift; index_flags=("$@"); break ;;
    -*) die "unknown option $1 (see --help)" ;;
    *) inputs+=("$1"); shift ;;
  esac
done
[[ "$shards" =~ ^[1-9][0-9]*$ ]] || die "--shards N: a whole number >= 1 is needed"
[ -n "$library" ] || die "--library OUT is needed"
[ ${#inputs[@]} -gt 0 ] || die "no folders or files to index given"
[[ "$cpus" =~ ^[1-9][0-9]*$ ]] || die "--cpus-per-task C: a whole number >= 1 is needed"
command -v sbatch >/dev/null || die "sbatch not found (is this a Slurm submit host?)"

abs() { case "$1" in /*) printf '%s\n' "$1" ;; *) printf '%s\n' "$PWD/$1" ;; esac; }
library=$(abs "$library")
[ -n "$workdir" ] || workdir="$library.shards"
workdir=$(abs "$workdir")
if [ -z "$inspire" ]; then
  if [ -x "$here/../../build/inspire" ]; then inspire="$here/../../build/inspire"; else inspire=$(command -v inspire || true); fi
fi
[ -n "$inspire" ] && [ -x "$inspire" ] || die "no inspire binary (give --inspire PATH)"
inspire=$(abs "$inspire")
abs_inputs=()
for i in "${inputs[@]}"; do [ -e "$i" ] || die "$i: no such file or folder"; abs_inputs+=("$(abs "$i")"); done
mkdir -p "$workdir/logs"

q() { local a out=""; for a in "$@"; do out+="${out:+ }$(printf '%q' "$a")"; done; printf '%s' "$out"; }
shard_lib() { printf '%s/shard-%s-of-%s.inspire' "$workdir" "$1" "$shards"; }
threads_flag='-j "${SLURM_CPUS_PER_TASK:-0}"'
[ -z "$threads" ] || threads_flag="-j $(q "$threads")"

# Task K: its shard of the files into its own library. $SLURM_ARRAY_TASK_ID expands on the node.
task="$(q "$inspire") index $(q "${abs_inputs[@]}") --library $(q "$workdir")/shard-\"\$SLURM_ARRAY_TASK_ID\"-of-$shards.inspire"
task+=" --shard \"\$SLURM_ARRAY_TASK_ID/$shards\" -q $threads_flag"
[ ${#index_flags[@]} -eq 0 ] || task+=" $(q "${index_flags[@]}")"
shard_libs=()
for ((k = 0; k < shards; k++)); do shard_libs+=("$(shard_lib "$k")"); done
merge="$(q "$inspire") library merge $(q "${shard_libs[@]}") --library $(q "$library") --replace -q"

# shellcheck disable=SC2086  # extra_sbatch is a list of options
array_id=$(sbatch --parsable $extra_sbatch --job-name=inspire-index --array="0-$((shards - 1))" \
  --cpus-per-task="$cpus" --output="$workdir/logs/index-%A_%a.out" --wrap "$task")
array_id=${array_id%%;*}
echo "array $array_id"
wait_flag=()
[ "$wait" = 0 ] || wait_flag=(--wait)
# shellcheck disable=SC2086
merge_id=$(sbatch --parsable $extra_sbatch "${wait_flag[@]}" --job-name=inspire-merge --dependency="afterok:$array_id" \
  --kill-on-invalid-dep=yes --output="$workdir/logs/merge-%j.out" --wrap "$merge") || {
  rc=$?
  echo "merge ${merge_id:-?} failed (exit $rc); see $workdir/logs" >&2
  exit "$rc"
}
merge_id=${merge_id%%;*}
echo "merge $merge_id"
if [ "$wait" = 1 ]; then
  # sbatch --wait returns 0 for a job cancelled before it ran (a task of the array failed):
  # ask for the job's end state while slurmctld still has it.
  state=$(scontrol show job -o "$merge_id" 2>/dev/null | grep -o 'JobState=[A-Z_]*' | cut -d= -f2 || true)
  if [ -n "$state" ] && [ "$state" != COMPLETED ]; then
    echo "merge $merge_id ended $state (a shard task failed?); see $workdir/logs" >&2
    exit 1
  fi
fi
