#!/usr/bin/env bash
# Install what is missing, build, then run the main job the way the service runs it: start
# volseg-server on loopback, submit the bundled sample with the reference client, write the
# parts into out/sample/, print a short summary, and stop the server.
set -euo pipefail
cd "$(dirname "$0")/.."
# VOLSEG_QUICKSTART_RUN_ONLY=1 skips install and build (the ctest `quickstart` uses it).
if [ -z "${VOLSEG_QUICKSTART_RUN_ONLY:-}" ]; then
  ./scripts/install-deps.sh
  ./scripts/build.sh
fi
BUILD=${VOLSEG_BUILD_DIR:-build}
OUT=${VOLSEG_QUICKSTART_OUT:-out/sample}
mkdir -p "$(dirname "$OUT")"
LOG=$(dirname "$OUT")/server.log

# Port 0: the server picks a free port and prints "volseg-server listening on HOST:PORT".
"$BUILD/server/volseg-server" --listen 127.0.0.1:0 >"$LOG" 2>&1 &
SERVER=$!
stop_server() { kill -TERM "$SERVER" 2>/dev/null && wait "$SERVER" 2>/dev/null || true; }
trap stop_server EXIT
ADDR=
for _ in $(seq 1 300); do
  ADDR=$(sed -n 's/^volseg-server listening on //p' "$LOG" | head -n 1)
  [ -n "$ADDR" ] && break
  kill -0 "$SERVER" 2>/dev/null || { cat "$LOG" >&2; echo "volseg-server did not start" >&2; exit 1; }
  sleep 0.1
done
[ -n "$ADDR" ] || { cat "$LOG" >&2; echo "volseg-server did not report its address" >&2; exit 1; }
echo "volseg-server on $ADDR (log: $LOG)"

"$BUILD/client/volseg" inspect samples/sphere_cap.obj
rm -rf "$OUT"
"$BUILD/client/volseg" submit samples/sphere_cap.obj --server "$ADDR" -o "$OUT"

stop_server
trap - EXIT
grep -q '"verified": true' "$OUT/report.json" ||
  { echo "report.json does not say verified: see $OUT/report.json" >&2; exit 1; }
echo
echo "Parts and report written to $OUT/:"
ls -1 "$OUT"
