#!/usr/bin/env bash
# Starts N local llanim processes of one data-parallel job, torchrun-style: each gets RANK,
# LOCAL_RANK, WORLD_SIZE, MASTER_ADDR and MASTER_PORT, and its output is prefixed with its rank.
#
#   scripts/launch.sh N [llanim arguments...]
#   scripts/launch.sh 2 train --config configs/demo_cross.yaml --out runs/cross
#
# Threads: unless the arguments say --threads, each process gets max(1, cores / N) LibTorch
# threads. Environment: LLANIM_BIN (default build/llanim), MASTER_ADDR (default 127.0.0.1),
# MASTER_PORT (default the first free port from 29500), LLANIM_LAUNCH_GRACE (seconds the other
# ranks get to stop by themselves once one has failed, default 60; then they are killed).
# Exit status: the first non-zero status of a rank, else 0. Multi-node and Slurm: README
# "Scaling out" (one such launcher per machine, or srun setting the variables itself).
set -uo pipefail

if [ $# -lt 1 ] || ! [[ "$1" =~ ^[1-9][0-9]*$ ]]; then
  echo "usage: scripts/launch.sh N [llanim arguments...]   (N: number of processes, at least 1)" >&2
  exit 2
fi
N=$1
shift
here=$(cd "$(dirname "$0")/.." && pwd)
BIN=${LLANIM_BIN:-$here/build/llanim}
if [ ! -x "$BIN" ]; then
  echo "launch: $BIN is not an executable (build first with scripts/build.sh, or set LLANIM_BIN)" >&2
  exit 2
fi
export MASTER_ADDR=${MASTER_ADDR:-127.0.0.1}
port_in_use() { (exec 3<>"/dev/tcp/$MASTER_ADDR/$1") 2>/dev/null; }
if [ -z "${MASTER_PORT:-}" ]; then
  MASTER_PORT=29500
  while port_in_use "$MASTER_PORT"; do MASTER_PORT=$((MASTER_PORT + 1)); done
fi
export MASTER_PORT WORLD_SIZE=$N
GRACE=${LLANIM_LAUNCH_GRACE:-60}

threads=()
case " $* " in
  *" --threads "*|*" --threads="*) ;;
  *) cores=$(nproc 2>/dev/null || echo 1); threads=(--threads $(( cores / N > 0 ? cores / N : 1 ))) ;;
esac

pids=()
for ((r = 0; r < N; r++)); do
  RANK=$r LOCAL_RANK=$r "$BIN" "${threads[@]}" "$@" > >(sed -u "s/^/[rank $r] /") 2> >(sed -u "s/^/[rank $r] /" >&2) &
  pids+=($!)
done

cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null; done; }
trap 'cleanup; exit 130' INT TERM

status=0
remaining=$N
deadline=0
while [ "$remaining" -gt 0 ]; do
  for i in "${!pids[@]}"; do
    p=${pids[$i]}
    [ -z "$p" ] && continue
    if ! kill -0 "$p" 2>/dev/null; then
      wait "$p"
      rc=$?
      pids[$i]=""
      remaining=$((remaining - 1))
      if [ "$rc" -ne 0 ] && [ "$status" -eq 0 ]; then
        status=$rc
        deadline=$((SECONDS + GRACE))
        echo "launch: rank $i exited with status $rc; the other ranks get ${GRACE} s to stop" >&2
      fi
    fi
  done
  if [ "$deadline" -gt 0 ] && [ "$SECONDS" -ge "$deadline" ] && [ "$remaining" -gt 0 ]; then
    echo "launch: killing the ranks still running" >&2
    cleanup
    deadline=0
  fi
  [ "$remaining" -gt 0 ] && sleep 0.2
done
wait  # the output filters
exit "$status"
