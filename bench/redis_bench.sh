#!/usr/bin/env bash
# Throughput of the in-memory store against the Redis store (issue 24, item 7):
# JOBS small jobs (the sphere-cap fixture at TETS tets) submitted at once, with
# 1, 2 and 4 workers; memory: one volseg-server --workers W; redis: a front end
# (--workers 0) and one volseg-worker --workers W on a redis-server with AOF
# (appendfsync always) that this script starts on a free port and removes.
# Prints one line per run: store, workers, seconds from the first submit to the
# last job final, jobs per second; then the per-job cost of Redis at equal workers.
#   bench/redis_bench.sh                 (VOLSEG_BUILD_DIR=build JOBS=32 TETS=3000 WORKERS="1 2 4")
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${VOLSEG_BUILD_DIR:-build}
V=$BUILD/client/volseg S=$BUILD/server/volseg-server W=$BUILD/server/volseg-worker
JOBS=${JOBS:-32} TETS=${TETS:-3000} WORKERS=${WORKERS:-"1 2 4"}
for b in "$V" "$S" "$W"; do [ -x "$b" ] || { echo "redis_bench: build $b first" >&2; exit 2; }; done
command -v redis-server >/dev/null || { echo "redis_bench: redis-server is missing" >&2; exit 2; }

tmp=$(mktemp -d)
pids=()
cleanup() {
  for p in "${pids[@]}"; do { kill -9 "$p" && wait "$p"; } 2>/dev/null || true; done
  rm -rf "$tmp"
}
trap cleanup EXIT

"$V" fixture sphere-cap -o "$tmp/in.drc" >/dev/null
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
redis-server --port "$port" --bind 127.0.0.1 --dir "$tmp" --appendonly yes --appendfsync always --save "" \
  --logfile "$tmp/redis.log" & pids+=($!)
until redis-cli -p "$port" ping >/dev/null 2>&1; do sleep 0.05; done
store="redis://127.0.0.1:$port"

# Starts a program that prints its address line; echoes the address.
start() {
  local out=$tmp/out.$RANDOM
  "$@" >"$out" 2>"$out.err" & pids+=($!)
  for _ in $(seq 200); do
    if grep -q "listening on\|running" "$out" 2>/dev/null; then break; fi
    sleep 0.05
  done
  sed -n 's/^volseg-server listening on //p' "$out"
}

# run STORE WORKERS -> "seconds"
run() {
  local kind=$1 w=$2 addr first=${#pids[@]}
  if [ "$kind" = memory ]; then
    addr=$(start "$S" --listen 127.0.0.1:0 --workers "$w" --queue-size 64 --log-level warn)
  else
    redis-cli -p "$port" flushall >/dev/null
    addr=$(start "$S" --listen 127.0.0.1:0 --store "$store" --workers 0 --queue-size 64 --log-level warn)
    start "$W" --store "$store" --workers "$w" --log-level warn >/dev/null
  fi
  local t0 t1 ids=()
  t0=$(date +%s.%N)
  for _ in $(seq "$JOBS"); do
    ids+=("$("$V" submit "$tmp/in.drc" --server "$addr" --detach -q --target-tets "$TETS")")
  done
  for id in "${ids[@]}"; do "$V" jobs watch "$id" -q --server "$addr" >/dev/null; done
  t1=$(date +%s.%N)
  local ok
  ok=$("$V" jobs list --all --state SUCCEEDED --server "$addr" | grep -c '^j-' || true)
  [ "$ok" = "$JOBS" ] || { echo "redis_bench: $ok of $JOBS jobs succeeded ($kind, $w workers)" >&2; exit 1; }
  for p in "${pids[@]:$first}"; do kill -TERM "$p" 2>/dev/null || true; wait "$p" 2>/dev/null || true; done
  pids=("${pids[@]:0:$first}")
  python3 -c "print(f'{$t1 - $t0:.2f}')"
}

echo "redis_bench: $JOBS jobs of $TETS tets, $(nproc) cores, load $(cut -d' ' -f1 /proc/loadavg)"
printf "%-7s %7s %9s %9s\n" store workers seconds jobs/s
declare -A secs
for w in $WORKERS; do
  for kind in memory redis; do
    s=$(run "$kind" "$w")
    secs[$kind$w]=$s
    printf "%-7s %7s %9s %9s\n" "$kind" "$w" "$s" "$(python3 -c "print(f'{$JOBS / $s:.2f}')")"
  done
done
for w in $WORKERS; do
  python3 -c "m, r = ${secs[memory$w]}, ${secs[redis$w]}; print(f'{$w} workers: Redis costs {(r - m) / $JOBS * 1000:+.0f} ms per job ({(r / m - 1) * 100:+.1f} %)')"
done
