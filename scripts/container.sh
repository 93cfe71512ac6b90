#!/usr/bin/env bash
# Build the volseg-server image (docker/Dockerfile), run it, wait for gRPC health
# SERVING, segment samples/sphere_cap.obj through it with the reference client,
# check the outputs, stop it with SIGTERM (exit 0 expected) and print a summary.
# Slow when the build cache is cold (20-40 min on 2 cores), so not part of every
# CI run: `scripts/test.sh --containers` or this script directly (docs/deployment.md).
#
# Environment (all optional):
#   CONTAINER_ENGINE   docker or podman (default: docker when its engine answers, else podman)
#   VOLSEG_IMAGE       image tag to build and run (default localhost/volseg:latest)
#   VOLSEG_BASE_IMAGE  base for both stages; default: Docker's debian:bookworm and
#                      debian:bookworm-slim, or with podman localhost/debian:bookworm-slim made
#                      here by mmdebstrap + podman import when missing (no registry needed)
#   VOLSEG_JOBS        compile jobs in the image build (default 2)
#   VOLSEG_PORT        gRPC port on 127.0.0.1 (default: a free one)
#   VOLSEG_CLIENT      `volseg` to drive the server with (default build/client/volseg when
#                      it exists, else the one inside the image; "image" forces that one)
#   VOLSEG_SKIP_BUILD  1: run the existing VOLSEG_IMAGE without building it
#   VOLSEG_CONTAINER_OUT  where the parts go (default out/container)
set -euo pipefail
cd "$(dirname "$0")/.."

say() { echo "container.sh: $*"; }
die() { echo "container.sh: error: $*" >&2; exit 1; }

ENGINE=${CONTAINER_ENGINE:-}
if [ -z "$ENGINE" ]; then
  if command -v docker >/dev/null && docker info >/dev/null 2>&1; then ENGINE=docker
  elif command -v podman >/dev/null; then ENGINE=podman
  else die "neither a running docker engine nor podman found"; fi
fi
IMAGE=${VOLSEG_IMAGE:-localhost/volseg:latest}
JOBS=${VOLSEG_JOBS:-2}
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
  fi
  BASE_ARGS=(--build-arg "BASE_IMAGE=$BASE" --build-arg "RUNTIME_IMAGE=$BASE")
fi

# ---- build -------------------------------------------------------------------
build_s=0
if [ "${VOLSEG_SKIP_BUILD:-0}" != 1 ]; then
  say "building $IMAGE with $ENGINE (jobs $JOBS; cold builds take 20-40 min on 2 cores)"
  t0=$(date +%s)
  "${ENG[@]}" build "${BUILD_FLAGS[@]}" "${BASE_ARGS[@]}" --build-arg "JOBS=$JOBS" \
    -f docker/Dockerfile -t "$IMAGE" .
  build_s=$(( $(date +%s) - t0 ))
fi
"${ENG[@]}" image inspect "$IMAGE" >/dev/null 2>&1 || die "no image $IMAGE"
size=$("${ENG[@]}" image inspect --format '{{.Size}}' "$IMAGE")
user=$("${ENG[@]}" image inspect --format '{{.Config.User}}' "$IMAGE")
[ -n "$user" ] && [ "$user" != root ] && [ "${user%%:*}" != 0 ] || die "the image runs as root ('$user')"

# ---- run ---------------------------------------------------------------------
PORT=${VOLSEG_PORT:-$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')}
ADDR=127.0.0.1:$PORT
cleanup() { "${ENG[@]}" rm -f "$NAME" >/dev/null 2>&1 || true; }
trap cleanup EXIT
say "running $IMAGE as $NAME on $ADDR"
"${ENG[@]}" run -d --name "$NAME" --network host "${RUN_FLAGS[@]}" -e "VOLSEG_SERVER=$ADDR" \
  "$IMAGE" --listen "$ADDR" --workers 2 --log-json >/dev/null

t0=$(date +%s)
until "${ENG[@]}" exec "$NAME" volseg health --quiet --timeout 2 2>/dev/null; do
  [ "$(( $(date +%s) - t0 ))" -lt 60 ] || { "${ENG[@]}" logs "$NAME" >&2; die "not SERVING after 60 s"; }
  sleep 1
done
ready_s=$(( $(date +%s) - t0 ))
say "SERVING after ${ready_s} s ($("${ENG[@]}" exec "$NAME" volseg health))"

# The image's own HEALTHCHECK, as the engine runs it (podman schedules it with
# systemd timers; without systemd it runs only on request, as here).
if [ "$ENGINE" = podman ]; then
  "${ENG[@]}" healthcheck run "$NAME" || die "podman healthcheck run: unhealthy"
fi
for _ in $(seq 60); do
  health=$("${ENG[@]}" inspect --format '{{.State.Health.Status}}' "$NAME")
  [ "$health" = starting ] || break
  sleep 1
done
[ "$health" = healthy ] || die "HEALTHCHECK status '$health'"

# ---- drive it with the reference client ---------------------------------------
rm -rf "$OUT"
mkdir -p "$(dirname "$OUT")"
CLIENT=${VOLSEG_CLIENT:-}
if [ -z "$CLIENT" ] && [ -x build/client/volseg ]; then CLIENT=build/client/volseg; fi
t0=$(date +%s)
if [ "$CLIENT" = image ]; then CLIENT=""; fi
if [ -n "$CLIENT" ]; then
  say "submitting samples/sphere_cap.obj with $CLIENT"
  "$CLIENT" submit samples/sphere_cap.obj --server "$ADDR" -q -o "$OUT"
else
  say "submitting samples/sphere_cap.obj with the image's volseg"
  "${ENG[@]}" exec "$NAME" volseg submit /usr/local/share/volseg/samples/sphere_cap.obj \
    --server "$ADDR" -q -o /tmp/out
  "${ENG[@]}" cp "$NAME:/tmp/out" "$OUT"
  CLIENT="volseg inside the image"
fi
job_s=$(( $(date +%s) - t0 ))

report=$OUT/report.json
[ -f "$report" ] || die "no $report"
python3 - "$OUT" <<'EOF' || die "output check failed"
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

# ---- graceful stop -------------------------------------------------------------
t0=$(date +%s)
"${ENG[@]}" stop --time 30 "$NAME" >/dev/null
stop_s=$(( $(date +%s) - t0 ))
code=$("${ENG[@]}" inspect --format '{{.State.ExitCode}}' "$NAME")
"${ENG[@]}" logs "$NAME" 2>&1 | grep -q '"server.stopped"' || die "no server.stopped in the logs"
[ "$code" = 0 ] || { "${ENG[@]}" logs "$NAME" >&2; die "exit code $code after SIGTERM"; }

echo
echo "container.sh summary"
echo "  engine        $ENGINE ($("${ENG[@]}" --version | head -n1))"
echo "  image         $IMAGE, $(( size / 1000000 )) MB, user $user, base ${BASE:-debian:bookworm / bookworm-slim}"
echo "  build         ${build_s} s$([ "${VOLSEG_SKIP_BUILD:-0}" = 1 ] && echo ' (skipped)')"
echo "  SERVING after ${ready_s} s; HEALTHCHECK $health"
echo "  job           samples/sphere_cap.obj in ${job_s} s with $CLIENT -> $OUT ($(ls "$OUT" | wc -l) files)"
echo "  SIGTERM       exit $code after ${stop_s} s"
