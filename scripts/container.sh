#!/usr/bin/env bash
# The multi-process setup of docker/compose.yaml in containers, end to end: build
# the volseg image (docker/Dockerfile) and a Redis image from Debian's redis-server
# (docker/redis.Dockerfile), run Redis (AOF), two front ends (volseg-server
# --workers 0) and N workers (volseg-worker), submit samples/sphere_cap.obj on
# front end A with the reference client, watch and fetch it on front end B, read
# it over REST on A, restart Redis and read it again, stop everything with SIGTERM
# (exit 0 expected) and print a summary. Installs podman, runc and mmdebstrap with
# apt-get when no docker engine answers and they are missing (root or sudo).
# Slow when the build cache is cold (20-40 min on 2 cores), so not part of CI:
# `scripts/test.sh --containers` or this script directly (docs/deployment.md).
#
# Environment (all optional):
#   CONTAINER_ENGINE   docker or podman (default: docker when its engine answers, else podman)
#   VOLSEG_IMAGE       image tag to build and run (default localhost/volseg:latest)
#   VOLSEG_REDIS_IMAGE Redis image (default localhost/volseg-redis:bookworm, built here)
#   VOLSEG_BASE_IMAGE  base for all stages; default: Docker's debian:bookworm and
#                      debian:bookworm-slim, or with podman localhost/debian:bookworm-slim made
#                      here by mmdebstrap + podman import when missing (no registry needed)
#   VOLSEG_DEBIAN_MIRROR, VOLSEG_DEBIAN_SECURITY  mirrors for mmdebstrap (default deb.debian.org)
#   VOLSEG_JOBS        compile jobs in the image build (default 2)
#   VOLSEG_WORKER_REPLICAS  worker containers (default 2), VOLSEG_WORKERS jobs each (default 2)
#   VOLSEG_CLIENT      `volseg` to drive the servers with (default build/client/volseg when
#                      it exists, else the one inside the image; "image" forces that one)
#   VOLSEG_SKIP_BUILD  1: run the existing images without building them
#   VOLSEG_CONTAINER_OUT  where the parts go (default out/container)
set -euo pipefail
cd "$(dirname "$0")/.."

say() { echo "container.sh: $*"; }
die() { echo "container.sh: error: $*" >&2; exit 1; }

# ---- engine --------------------------------------------------------------------
# podman, runc (the OCI runtime used here; Debian's podman would pull crun) and
# mmdebstrap (the base image) from the Debian archive, when missing.
install_podman() {
  local missing=() t
  for t in podman runc mmdebstrap; do command -v "$t" >/dev/null || missing+=("$t"); done
  [ ${#missing[@]} -eq 0 ] && return 0
  command -v apt-get >/dev/null ||
    die "neither a running docker engine nor ${missing[*]} found, and no apt-get to install them"
  local sudo=()
  if [ "$(id -u)" != 0 ]; then
    command -v sudo >/dev/null || die "${missing[*]} missing: run as root or install sudo (apt-get install podman runc mmdebstrap)"
    sudo=(sudo)
  fi
  say "installing podman runc mmdebstrap with apt-get (${missing[*]} missing)"
  "${sudo[@]}" apt-get update -qq
  "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
    podman runc mmdebstrap
  for t in podman runc mmdebstrap; do command -v "$t" >/dev/null || die "apt-get did not install $t"; done
}

ENGINE=${CONTAINER_ENGINE:-}
if [ -z "$ENGINE" ]; then
  if command -v docker >/dev/null && docker info >/dev/null 2>&1; then ENGINE=docker; else ENGINE=podman; fi
fi
case "$ENGINE" in
  docker) command -v docker >/dev/null || die "CONTAINER_ENGINE=docker but no docker command" ;;
  podman) install_podman ;;
  *) die "CONTAINER_ENGINE '$ENGINE' is neither docker nor podman" ;;
esac
IMAGE=${VOLSEG_IMAGE:-localhost/volseg:latest}
REDIS_IMAGE=${VOLSEG_REDIS_IMAGE:-localhost/volseg-redis:bookworm}
JOBS=${VOLSEG_JOBS:-2}
REPLICAS=${VOLSEG_WORKER_REPLICAS:-2}
WORKERS=${VOLSEG_WORKERS:-2}
OUT=${VOLSEG_CONTAINER_OUT:-out/container}
NAME=volseg-check-$$

# podman here: runc (crun is absent), host networking for apt, and rlimits the
# sandbox allows; HEALTHCHECK is only kept in the docker image format.
ENG=("$ENGINE")
BUILD_FLAGS=() RUN_FLAGS=()
if [ "$ENGINE" = podman ]; then
  ENG=(podman --runtime "${VOLSEG_OCI_RUNTIME:-runc}")
  LIMITS=(--ulimit nofile=20000:20000 --ulimit nproc=32768:32768)
  BUILD_FLAGS=(--network host --format docker "${LIMITS[@]}")
  RUN_FLAGS=("${LIMITS[@]}")
fi

# ---- base image --------------------------------------------------------------
BASE_ARGS=()
BASE=${VOLSEG_BASE_IMAGE:-}
LOCAL_BASE=localhost/debian:bookworm-slim
if [ -z "$BASE" ] && [ "$ENGINE" = podman ]; then BASE=$LOCAL_BASE; fi
if [ -n "$BASE" ]; then
  if ! "${ENG[@]}" image inspect "$BASE" >/dev/null 2>&1; then
    [ "$BASE" = "$LOCAL_BASE" ] || die "base image $BASE not found"
    command -v mmdebstrap >/dev/null || die "mmdebstrap is needed to make $BASE (apt-get install mmdebstrap)"
    # The mirror this machine's apt uses (deb.debian.org unless configured otherwise).
    MIRROR=${VOLSEG_DEBIAN_MIRROR:-http://deb.debian.org/debian}
    SECURITY=${VOLSEG_DEBIAN_SECURITY:-http://deb.debian.org/debian-security}
    tar=$(mktemp --suffix=.tar)
    say "making $BASE with mmdebstrap --variant=minbase bookworm ($MIRROR)"
    t0=$(date +%s)
    # Like Docker's bookworm-slim: no manuals, documentation or translations, now or
    # for packages installed later (the options stay in /etc/dpkg/dpkg.cfg.d/).
    mmdebstrap --quiet --variant=minbase \
      --dpkgopt='path-exclude=/usr/share/man/*' --dpkgopt='path-exclude=/usr/share/info/*' \
      --dpkgopt='path-exclude=/usr/share/doc/*' --dpkgopt='path-include=/usr/share/doc/*/copyright' \
      --dpkgopt='path-exclude=/usr/share/locale/*' --dpkgopt='path-include=/usr/share/locale/locale.alias' \
      bookworm "$tar" \
      "deb $MIRROR bookworm main" "deb $MIRROR bookworm-updates main" \
      "deb $SECURITY bookworm-security main"
    "${ENG[@]}" import --change 'CMD ["/bin/bash"]' "$tar" "$BASE" >/dev/null
    rm -f "$tar"
    say "base image made in $(( $(date +%s) - t0 )) s"
  fi
  BASE_ARGS=(--build-arg "BASE_IMAGE=$BASE" --build-arg "RUNTIME_IMAGE=$BASE")
fi

# ---- build -------------------------------------------------------------------
build_s=0 redis_build_s=0
if [ "${VOLSEG_SKIP_BUILD:-0}" != 1 ]; then
  say "building $IMAGE with $ENGINE (jobs $JOBS; cold builds take 20-40 min on 2 cores)"
  t0=$(date +%s)
  "${ENG[@]}" build "${BUILD_FLAGS[@]}" "${BASE_ARGS[@]}" --build-arg "JOBS=$JOBS" \
    -f docker/Dockerfile -t "$IMAGE" .
  build_s=$(( $(date +%s) - t0 ))
  if [ -z "${VOLSEG_REDIS_IMAGE:-}" ]; then
    say "building $REDIS_IMAGE from Debian's redis-server"
    t0=$(date +%s)
    empty=$(mktemp -d)
    redis_base=${BASE:-debian:bookworm-slim}
    "${ENG[@]}" build "${BUILD_FLAGS[@]}" --build-arg "BASE_IMAGE=$redis_base" \
      -f docker/redis.Dockerfile -t "$REDIS_IMAGE" "$empty"
    rmdir "$empty"
    redis_build_s=$(( $(date +%s) - t0 ))
  fi
fi
for i in "$IMAGE" "$REDIS_IMAGE"; do "${ENG[@]}" image inspect "$i" >/dev/null 2>&1 || die "no image $i"; done
size=$("${ENG[@]}" image inspect --format '{{.Size}}' "$IMAGE")
redis_size=$("${ENG[@]}" image inspect --format '{{.Size}}' "$REDIS_IMAGE")
user=$("${ENG[@]}" image inspect --format '{{.Config.User}}' "$IMAGE")
[ -n "$user" ] && [ "$user" != root ] && [ "${user%%:*}" != 0 ] || die "the image runs as root ('$user')"

# ---- run: Redis, front ends A and B, the workers -------------------------------
# Host networking on 127.0.0.1 with free ports (no port mapping, no container
# network needed); otherwise the flags of docker/compose.yaml.
free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
REDIS_PORT=$(free_port) GRPC_A=$(free_port) GRPC_B=$(free_port) HTTP_A=$(free_port) HTTP_B=$(free_port)
STORE=redis://127.0.0.1:$REDIS_PORT
CONTAINERS=()
cleanup() {
  for c in "${CONTAINERS[@]}"; do "${ENG[@]}" rm -f "$c" >/dev/null 2>&1 || true; done
  "${ENG[@]}" volume rm -f "$NAME-redis" >/dev/null 2>&1 || true
}
trap cleanup EXIT
logs() { for c in "${CONTAINERS[@]}"; do echo "--- $c" >&2; "${ENG[@]}" logs "$c" 2>&1 | tail -n 20 >&2 || true; done; }
fail() { logs; die "$@"; }
run() {  # NAME IMAGE-AND-ARGS...
  local name=$1; shift
  CONTAINERS+=("$name")
  "${ENG[@]}" run -d --name "$name" --network host "${RUN_FLAGS[@]}" "$@" >/dev/null
}
# Until the command succeeds or `seconds` pass.
wait_for() {  # SECONDS WHAT COMMAND...
  local seconds=$1 what=$2 t0; shift 2
  t0=$(date +%s)
  until "$@" >/dev/null 2>&1; do
    [ "$(( $(date +%s) - t0 ))" -lt "$seconds" ] || fail "$what: not after $seconds s"
    sleep 0.5
  done
}
redis_ping() { [ "$("${ENG[@]}" exec "$NAME-redis" redis-cli -p "$REDIS_PORT" ping)" = PONG ]; }
# Container NAME logged EVENT (JSON logs), on a line that contains TEXT too.
# (grep -c reads everything: with pipefail, a `grep -q` ending a pipe early can fail it.)
logged() {
  local log
  log=$("${ENG[@]}" logs "$1" 2>&1)
  [ "$(grep -F "\"$2\"" <<<"$log" | grep -cF -- "${3:-}")" -gt 0 ]
}

say "running Redis on 127.0.0.1:$REDIS_PORT, front ends on gRPC :$GRPC_A/:$GRPC_B and HTTP :$HTTP_A/:$HTTP_B, $REPLICAS workers x $WORKERS"
t_up=$(date +%s)
run "$NAME-redis" -v "$NAME-redis:/data" "$REDIS_IMAGE" \
  redis-server --port "$REDIS_PORT" --bind 127.0.0.1 --dir /data \
  --appendonly yes --appendfsync always --save "" --protected-mode no
wait_for 30 "Redis PONG" redis_ping
for side in A B; do
  if [ "$side" = A ]; then g=$GRPC_A h=$HTTP_A; else g=$GRPC_B h=$HTTP_B; fi
  run "$NAME-$side" --read-only --tmpfs /tmp -e "VOLSEG_SERVER=127.0.0.1:$g" "$IMAGE" \
    --listen "127.0.0.1:$g" --http-listen "127.0.0.1:$h" --store "$STORE" --workers 0 \
    --queue-size 64 --visibility-s 10 --log-json
done
for i in $(seq "$REPLICAS"); do
  run "$NAME-w$i" --read-only --tmpfs /tmp --entrypoint volseg-worker "$IMAGE" \
    --store "$STORE" --workers "$WORKERS" --visibility-s 10 --log-json
done
for side in A B; do
  wait_for 60 "front end $side SERVING" "${ENG[@]}" exec "$NAME-$side" volseg health --quiet --timeout 2
done
for i in $(seq "$REPLICAS"); do
  wait_for 30 "worker $i started" logged "$NAME-w$i" worker.started
done
ready_s=$(( $(date +%s) - t_up ))
say "all SERVING after ${ready_s} s"
# The image's own HEALTHCHECK, as the engine runs it (podman schedules it with
# systemd timers; without systemd it runs only on request, as here).
if [ "$ENGINE" = podman ]; then
  "${ENG[@]}" healthcheck run "$NAME-A" || fail "podman healthcheck run: front end A unhealthy"
fi
health=starting
for _ in $(seq 60); do
  health=$("${ENG[@]}" inspect --format '{{.State.Health.Status}}' "$NAME-A")
  [ "$health" = starting ] || break
  sleep 1
done
[ "$health" = healthy ] || fail "HEALTHCHECK of front end A: '$health'"

# ---- drive it with the reference client ---------------------------------------
# `volseg` on the host, or inside front end A (outputs come back as a tar stream:
# its /tmp is a tmpfs the engine cannot copy from).
rm -rf "$OUT"
mkdir -p "$OUT"
CLIENT=${VOLSEG_CLIENT:-}
if [ -z "$CLIENT" ] && [ -x build/client/volseg ]; then CLIENT=build/client/volseg; fi
[ "$CLIENT" = image ] && CLIENT=""
SAMPLE=samples/sphere_cap.obj
if [ -n "$CLIENT" ]; then
  client() { "$CLIENT" "$@"; }
  fetch_to() { "$CLIENT" jobs fetch "$1" --server "$2" -q -o "$3"; }
  client_name=$CLIENT
else
  SAMPLE=/usr/local/share/volseg/samples/sphere_cap.obj
  client() { "${ENG[@]}" exec "$NAME-A" volseg "$@"; }
  fetch_to() {
    "${ENG[@]}" exec "$NAME-A" sh -c "volseg jobs fetch $1 --server $2 -q -o /tmp/out && tar -C /tmp/out -c ." |
      tar -x -C "$3"
  }
  client_name="volseg inside front end A"
fi
t0=$(date +%s)
say "submitting $SAMPLE on front end A with $client_name; watching and fetching it on B"
ID=$(client submit "$SAMPLE" --server "127.0.0.1:$GRPC_A" --detach -q --label container.sh) ||
  fail "submit on front end A failed"
client jobs watch "$ID" --server "127.0.0.1:$GRPC_B" -q >/dev/null || fail "job $ID did not succeed (watched on B)"
fetch_to "$ID" "127.0.0.1:$GRPC_B" "$OUT" || fail "fetch of $ID from front end B failed"
job_s=$(( $(date +%s) - t0 ))
ran_on=""
for i in $(seq "$REPLICAS"); do
  if logged "$NAME-w$i" job.succeeded "\"$ID\""; then ran_on+="w$i "; fi
done
[ -n "$ran_on" ] || fail "no worker logged job.succeeded for $ID"

python3 - "$OUT" <<'EOF' || fail "output check failed"
import json, os, sys
out = sys.argv[1]
r = json.load(open(os.path.join(out, "report.json")))
q = r.get("quality") or {}
assert q.get("verified") is True, f"report.json: quality.verified is {q.get('verified')!r}: {q.get('message')}"
parts = r["parts"]
assert len(parts) >= 2, f"{len(parts)} parts"
for p in parts:
    f = os.path.join(out, p["file"])
    assert os.path.getsize(f) > 84, f"{f} is empty"
assert os.path.getsize(os.path.join(out, "assembly.3mf")) > 0
print(f"container.sh: {len(parts)} parts, verified, volume error {q['relative_volume_error']:.2e}")
EOF

# The same job over REST on front end A: the Job, and part 0 as STL.
rest_check() {
  python3 - "http://127.0.0.1:$HTTP_A" "$ID" "$OUT/report.json" <<'EOF'
import json, sys, urllib.request
base, job_id, report = sys.argv[1:4]
job = json.load(urllib.request.urlopen(f"{base}/v1/jobs/{job_id}", timeout=10))
assert job["state"] == "SUCCEEDED", job["state"]
n = len(json.load(open(report))["parts"])
assert len(job["result"]["parts"]) == n, (len(job["result"]["parts"]), n)
with urllib.request.urlopen(f"{base}/v1/jobs/{job_id}/parts/0?format=stl", timeout=10) as r:
    stl = r.read()
assert len(stl) > 84 and len(stl) == 84 + 50 * int.from_bytes(stl[80:84], "little"), len(stl)
print(f"container.sh: REST on front end A: SUCCEEDED, {n} parts, part 0 as STL {len(stl)} bytes")
EOF
}
rest_check || fail "REST check on front end A failed"

# Redis restarted (AOF): the front ends reconnect and the job is still there.
t0=$(date +%s)
"${ENG[@]}" restart --time 10 "$NAME-redis" >/dev/null
wait_for 30 "Redis PONG after the restart" redis_ping
for side in A B; do
  wait_for 60 "front end $side SERVING after the Redis restart" \
    "${ENG[@]}" exec "$NAME-$side" volseg health --quiet --timeout 2
done
wait_for 30 "job $ID after the Redis restart" rest_check
restart_s=$(( $(date +%s) - t0 ))
say "after the Redis restart (${restart_s} s) job $ID is still SUCCEEDED"

# ---- graceful stop: workers, front ends, Redis ---------------------------------
stop_one() {  # NAME EVENT: SIGTERM, exit 0 and EVENT in the JSON logs
  "${ENG[@]}" stop --time 30 "$1" >/dev/null
  local code
  code=$("${ENG[@]}" inspect --format '{{.State.ExitCode}}' "$1")
  [ "$code" = 0 ] || fail "$1: exit code $code after SIGTERM"
  logged "$1" "$2" || fail "$1: no $2 in its logs"
}
t0=$(date +%s)
for i in $(seq "$REPLICAS"); do stop_one "$NAME-w$i" worker.stopped; done
for side in A B; do stop_one "$NAME-$side" server.stopped; done
"${ENG[@]}" stop --time 10 "$NAME-redis" >/dev/null
stop_s=$(( $(date +%s) - t0 ))

echo
echo "container.sh summary"
echo "  engine        $ENGINE ($("${ENG[@]}" --version | head -n1))"
echo "  images        $IMAGE $(( size / 1000000 )) MB (user $user), $REDIS_IMAGE $(( redis_size / 1000000 )) MB, base ${BASE:-debian:bookworm / bookworm-slim}"
echo "  build         ${build_s} s, Redis image ${redis_build_s} s$([ "${VOLSEG_SKIP_BUILD:-0}" = 1 ] && echo ' (skipped)')"
echo "  processes     Redis, front ends A and B, $REPLICAS workers x $WORKERS; all SERVING after ${ready_s} s; HEALTHCHECK $health"
echo "  job           $ID: submitted on A, watched and fetched on B in ${job_s} s with $client_name -> $OUT ($(ls "$OUT" | wc -l) files); ran on worker ${ran_on% }"
echo "  REST          on A: the job and part 0 as STL"
echo "  Redis restart the job still readable after ${restart_s} s"
echo "  SIGTERM       every worker and front end exit 0 (${stop_s} s)"
