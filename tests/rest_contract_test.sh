#!/usr/bin/env bash
# The REST face's real answers validated against docs/openapi.yaml by Prism's
# validating proxy (@stoplight/prism-cli), and its event stream read by the
# WHATWG EventSource of the npm `eventsource` package: tests/node/rest_contract.mjs.
# Usage: rest_contract_test.sh VOLSEG_SERVER SOURCE_DIR  (needs node + npm; the npm registry once)
set -euo pipefail
server_bin=$1
src=$(cd "$2" && pwd)
node_dir=$src/tests/node
if ! command -v npm >/dev/null; then
  echo "rest_contract_test: npm not found (install Node.js >= 20 and npm)" >&2
  exit 1
fi
# Pinned in tests/node/package-lock.json; installed once per checkout.
if ! cmp -s "$node_dir/package-lock.json" "$node_dir/node_modules/.volseg-lock" 2>/dev/null; then
  (cd "$node_dir" && npm ci --no-audit --no-fund --loglevel=error >&2 && cp package-lock.json node_modules/.volseg-lock)
fi
work=$(mktemp -d)
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT
# Waits (up to $3 s) for a line of file $1 matching $2, prints its capture.
wait_for() {
  for _ in $(seq 1 $(($3 * 10))); do
    if line=$(sed -n "s/$2/\\1/p" "$1" | head -1) && [ -n "$line" ]; then echo "$line"; return 0; fi
    sleep 0.1
  done
  echo "rest_contract_test: no '$2' in $1 after $3 s:" >&2
  cat "$1" >&2
  return 1
}
echo s3cret-contract > "$work/token"
"$server_bin" --listen 127.0.0.1:0 --http-listen 127.0.0.1:0 --workers 1 \
  --auth-token-file "$work/token" > "$work/server.out" 2> "$work/server.log" &
pids+=($!)
http=$(wait_for "$work/server.out" '^volseg-server http listening on \(.*\)$' 30)
"$node_dir/node_modules/.bin/prism" proxy "$src/docs/openapi.yaml" "http://$http" --host 127.0.0.1 --port 0 \
  > "$work/prism.log" 2>&1 &
pids+=($!)
prism=$(wait_for "$work/prism.log" '.*Prism is listening on \(http:[^ ]*\).*' 120)
status=0
node "$node_dir/rest_contract.mjs" "http://$http" "$prism" s3cret-contract "$src/samples/sphere_cap.obj" || status=$?
if [ "$status" != 0 ]; then
  echo "--- server log" >&2
  tail -40 "$work/server.log" >&2
fi
exit "$status"
