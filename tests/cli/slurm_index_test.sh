#!/usr/bin/env bash
# A single-node Slurm cluster on this machine runs scripts/slurm/index_array.sh: a 4-task job
# array of `inspire index --shard K/4` over a small generated folder, then the merge job that
# depends on it. The merged library must give the same search and suggestion pages as a
# one-machine index of the folder.
#
#   tests/cli/slurm_index_test.sh SOURCE_DIR BUILD_DIR
#
# Everything lives in a temporary folder: a generated munge key and slurm.conf, munged's
# socket, the daemons' state, spool and logs. munged, slurmctld and slurmd listen on this
# machine only (a unix socket; 127.0.0.1 on random ports), run as root (as CI does) and are
# stopped at the end whatever happens. Every wait is bounded.
# Exit 77 (skipped) only when Slurm or munge is not installed and CI is unset; with CI set,
# a missing Slurm is a failure (`make deps` installs slurmctld, slurmd, slurm-client, munge).
# Runs as root (CI does); otherwise it fails saying so.
set -uo pipefail

src=${1:?source dir}
build=${2:?build dir}
inspire="$build/inspire"
say() { echo "slurm_index_test: $*"; }
fail() { say "FAIL: $*"; exit 1; }

missing=()
for b in munged slurmctld slurmd sbatch sinfo squeue scontrol; do
  command -v "$b" >/dev/null 2>&1 || [ -x "/usr/sbin/$b" ] || missing+=("$b")
done
if [ ${#missing[@]} -gt 0 ]; then
  if [ -n "${CI:-}" ]; then fail "not installed: ${missing[*]} (make deps installs slurmctld slurmd slurm-client munge)"; fi
  say "skipped: not installed: ${missing[*]}"
  exit 77
fi
[ "$(id -u)" = 0 ] || fail "needs root (slurmd launches the jobs)"
[ -x "$inspire" ] || fail "$inspire is not built"
PATH="$PATH:/usr/sbin"

tmp=$(mktemp -d "${TMPDIR:-/tmp}/inspire-slurm.XXXXXX")
pids=()
cleanup() {
  local p
  # Jobs still running (a failed or interrupted run) are cancelled through this cluster first.
  if [ -n "${SLURM_CONF:-}" ] && [ ${#pids[@]} -gt 1 ]; then
    timeout 5 scancel --quiet --user=root 2>/dev/null
    for _ in $(seq 20); do [ -z "$(timeout 2 squeue -h -o %i 2>/dev/null)" ] && break; sleep 0.5; done
  fi
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null; done
  for p in "${pids[@]}"; do
    for _ in $(seq 50); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$p" 2>/dev/null
  done
  rm -rf "$tmp"
}
trap cleanup EXIT
trap 'exit 1' INT TERM

dump_logs() {
  for f in "$tmp"/log/*.log "$tmp"/work/*.shards/logs/*.out; do
    [ -f "$f" ] || continue
    echo "---- $f"; tail -n 30 "$f"
  done
}

mkdir -p "$tmp/log" "$tmp/state" "$tmp/spool" "$tmp/munge" "$tmp/work"
chmod 700 "$tmp/munge"

# munge: a fresh key, a private socket.
dd if=/dev/urandom of="$tmp/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$tmp/munge/munge.key"
socket="$tmp/munge/munge.socket"
munged --force --foreground --key-file="$tmp/munge/munge.key" --socket="$socket" \
  --pid-file="$tmp/munge/munged.pid" --seed-file="$tmp/munge/munged.seed" --log-file="$tmp/log/munged.log" \
  >"$tmp/log/munged.out" 2>&1 &
pids+=($!)
for _ in $(seq 50); do [ -S "$socket" ] && break; sleep 0.1; done
[ -S "$socket" ] || { dump_logs; fail "munged did not start"; }

# slurm.conf: one node (this host, as 127.0.0.1), one partition, no accounting, no cgroups.
host=$(hostname -s)
port=$((20000 + RANDOM % 20000))
cpus=$(nproc)
cat >"$tmp/slurm.conf" <<CONF
ClusterName=inspiretest
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
CommunicationParameters=NoInAddrAny,NoCtldInAddrAny
AuthType=auth/munge
AuthInfo=socket=$socket
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
SlurmctldLogFile=$tmp/log/slurmctld.log
SlurmdLogFile=$tmp/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/builtin
SchedulerParameters=sched_interval=1
DependencyParameters=kill_invalid_depend
MpiDefault=none
ReturnToService=2
MailProg=/bin/true
SlurmctldTimeout=30
SlurmdTimeout=30
InactiveLimit=0
MinJobAge=30
KillWait=5
NodeName=inspirenode NodeHostname=$host NodeAddr=127.0.0.1 CPUs=$cpus State=UNKNOWN
PartitionName=main Nodes=inspirenode Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$tmp/slurm.conf"

slurmctld -D -c -f "$SLURM_CONF" >"$tmp/log/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D -f "$SLURM_CONF" -N inspirenode >"$tmp/log/slurmd.out" 2>&1 &
pids+=($!)
state=""
for _ in $(seq 60); do
  state=$(timeout 5 sinfo -h -n inspirenode -o %T 2>/dev/null | head -n1)
  [ "$state" = idle ] && break
  sleep 0.5
done
[ "$state" = idle ] || { dump_logs; fail "the node did not come up (state '$state')"; }
if command -v ss >/dev/null; then  # the daemons listen on the loopback address only
  wide=$(ss -ltnpH 2>/dev/null | grep -E 'slurm(ctld|d)' | awk '{print $4}' | grep -v '^127\.' || true)
  [ -z "$wide" ] || fail "a Slurm daemon listens beyond this machine: $wide"
fi
say "cluster up: node inspirenode idle ($cpus CPUs), slurmctld on 127.0.0.1:$port"

# A small folder, indexed on one machine and on the cluster.
"$inspire" generate-library --out "$tmp/models" --per-class 2 >/dev/null || fail "generate-library"
"$inspire" index "$tmp/models" --library "$tmp/work/one.inspire" --samples 500 -q >/dev/null || fail "one-machine index"
t0=$(date +%s)
out=$(timeout 150 "$src/scripts/slurm/index_array.sh" --shards 4 --library "$tmp/work/merged.inspire" \
  --inspire "$inspire" --threads 1 --wait "$tmp/models" -- --samples 500 2>&1)
rc=$?
echo "$out"
[ $rc = 0 ] || { dump_logs; fail "index_array.sh exited $rc"; }
say "array and merge done in $(( $(date +%s) - t0 )) s"
for k in 0 1 2 3; do
  [ -f "$tmp/work/merged.inspire.shards/shard-$k-of-4.inspire" ] || { dump_logs; fail "shard $k's library is missing"; }
done
[ -f "$tmp/work/merged.inspire" ] || { dump_logs; fail "no merged library"; }

# The same pages, but for what differs between two libraries of the same models (ids, times,
# the library's name).
strip() { grep -v -E '"(id|model_id|seconds|scan_ms|library)":'; }
checked=0
for q in "$tmp"/models/*/*.off; do
  for cmd in search suggest; do
    a=$("$inspire" "$cmd" "$q" --library "$tmp/work/one.inspire" --json 2>/dev/null | strip) || fail "$cmd on the one-machine library"
    b=$("$inspire" "$cmd" "$q" --library "$tmp/work/merged.inspire" --json 2>/dev/null | strip) || fail "$cmd on the merged library"
    [ -n "$a" ] || fail "empty $cmd page"
    [ "$a" = "$b" ] || { diff <(echo "$a") <(echo "$b") | head -20; fail "$cmd pages differ for $q"; }
  done
  checked=$((checked + 1))
  [ $checked -ge 3 ] && break
done
n_one=$("$inspire" search "$q" --library "$tmp/work/one.inspire" --json | grep -o '"library_models": [0-9]*')
n_merged=$("$inspire" search "$q" --library "$tmp/work/merged.inspire" --json | grep -o '"library_models": [0-9]*')
[ "$n_one" = "$n_merged" ] || fail "model counts differ: $n_one vs $n_merged"
# A failing array (a flag every task refuses) fails the script, and no library is written.
if timeout 120 "$src/scripts/slurm/index_array.sh" --shards 2 --library "$tmp/work/bad.inspire" --inspire "$inspire" \
  --threads 1 --wait "$tmp/models" -- --samples 5 >"$tmp/log/bad.out" 2>&1; then
  cat "$tmp/log/bad.out"; fail "index_array.sh succeeded with failing tasks"
fi
[ ! -e "$tmp/work/bad.inspire" ] || fail "a library was written by a failed array"
say "1 passed, 0 failed: merged library of a 4-task Slurm array = one-machine index ($n_merged; $checked queries, search and suggest)"
