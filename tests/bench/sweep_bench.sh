#!/usr/bin/env bash
# Sweep throughput (docs/BENCHMARKS.md "Sweeps"): one sweep of 40 short runs
# (the sphere, 1 simulated s, each its own `direx run --in-process`), from
# scratch with --jobs 1 and with --jobs 2, interleaved round by round so that
# the machine's load hits both alike; with --slurm also on a single-node Slurm
# that this script starts (munged, slurmctld, slurmd on 127.0.0.1, config and
# state in a temporary folder, stopped at the end), throttled to 2 tasks at
# once: the Slurm backend's overhead per run over the local pool.
# Prints the wall seconds of each sweep and the ratios of each round.
# Usage: tests/bench/sweep_bench.sh [BIN_DIR] [ROUNDS] [--slurm]
set -euo pipefail
bin="${1:-build/bin}"
rounds="${2:-1}"
slurm="${3:-}"
out="$(mktemp -d /tmp/direx-sweep-bench-XXXXXX)"
pids=()
cleanup() {
  for ((i = ${#pids[@]} - 1; i >= 0; i--)); do kill "${pids[i]}" 2>/dev/null || true; done
  for pid in "${pids[@]}"; do while kill -0 "$pid" 2>/dev/null; do sleep 0.2; done; done
  rm -rf "$out"
}
trap cleanup EXIT
cat >"$out/sweep.pbtxt" <<SPEC
name: "bench"
duration_s: 1
domain_id: 99
robots { id: 0 kind: SPHERE }
sim { sphere { angular_velocity_sensors: true } fixed_start: true }
controller { form: MOTOR_SPACE drive_motors: true noise { kind: COLORED_UNIFORM strength: 0.1 tau: 0.25 } }
sweep { repeats: 40 slurm { throttle: 2 } }
SPEC

if [[ "$slurm" == "--slurm" ]]; then
  c="$out/cluster"
  mkdir -p "$c/munge" "$c/state" "$c/spool"
  chmod 711 "$c/munge"
  head -c 1024 /dev/urandom >"$c/munge/munge.key"
  chmod 400 "$c/munge/munge.key"
  /usr/sbin/munged -F -f --key-file="$c/munge/munge.key" --socket="$c/munge/socket" \
    --pid-file="$c/munge/pid" --seed-file="$c/munge/seed" --log-file="$c/munge/log" >"$c/munged.out" 2>&1 &
  pids+=($!)
  for _ in $(seq 100); do [[ -S "$c/munge/socket" ]] && break; sleep 0.1; done
  cat >"$c/slurm.conf" <<CONF
ClusterName=direxbench
SlurmctldHost=localhost(127.0.0.1)
SlurmctldPort=16917
SlurmdPort=16918
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$c/munge/socket
StateSaveLocation=$c/state
SlurmdSpoolDir=$c/spool
SlurmctldPidFile=$c/slurmctld.pid
SlurmdPidFile=$c/slurmd.pid
SlurmctldLogFile=$c/slurmctld.log
SlurmdLogFile=$c/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
NodeName=localhost NodeAddr=127.0.0.1 CPUs=2 State=UNKNOWN
PartitionName=direx Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
  export SLURM_CONF="$c/slurm.conf"
  /usr/sbin/slurmctld -D -i -f "$SLURM_CONF" >"$c/slurmctld.out" 2>&1 &
  pids+=($!)
  /usr/sbin/slurmd -D -N localhost -f "$SLURM_CONF" >"$c/slurmd.out" 2>&1 &
  pids+=($!)
  for _ in $(seq 600); do [[ "$(sinfo -h -o %T 2>/dev/null)" == idle* ]] && break; sleep 0.1; done
fi

sweep() {  # sweep NAME ARGS...: wall seconds of a sweep from scratch
  local name="$1"
  shift
  rm -rf "$out/$name"
  local t0
  t0=$(date +%s.%N)
  "$bin/direx" sweep "$out/sweep.pbtxt" --out "$out/$name" --quiet "$@" >/dev/null 2>"$out/$name.log" ||
    { cat "$out/$name.log" >&2; exit 1; }
  echo "$(date +%s.%N) - $t0" | bc
}
printf 'round\tjobs1_s\tjobs2_s\tjobs1/jobs2'
[[ "$slurm" == "--slurm" ]] && printf '\tslurm2_s\tslurm_overhead_per_run_s'
printf '\n'
for r in $(seq 1 "$rounds"); do
  one=$(sweep one --jobs 1)
  two=$(sweep two --jobs 2)
  printf '%s\t%.1f\t%.1f\t%.2f' "$r" "$one" "$two" "$(echo "$one / $two" | bc -l)"
  if [[ "$slurm" == "--slurm" ]]; then
    s=$(sweep slurm --backend slurm)
    cmp -s "$out/slurm/results.csv" "$out/two/results.csv" || { echo "slurm results differ" >&2; exit 1; }
    # Two at once either way: the extra wall time per run, times the 2 slots.
    printf '\t%.1f\t%.2f' "$s" "$(echo "($s - $two) * 2 / 40" | bc -l)"
  fi
  printf '\n'
done
