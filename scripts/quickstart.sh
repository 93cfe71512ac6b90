#!/usr/bin/env bash
# Install what is missing, build, and segment the bundled sample into out/sample/.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
./scripts/build.sh
BIN=${VOLSEG_BUILD_DIR:-build}/client/volseg
"$BIN" inspect samples/sphere_cap.obj
"$BIN" segment samples/sphere_cap.obj -o out/sample
echo
echo "Parts and report written to out/sample/:"
ls -1 out/sample
