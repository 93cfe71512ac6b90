#!/usr/bin/env bash
# Install what is missing, build, and run every test (the CI entry point: .ci/run calls this).
# --containers: then also build, run and drive the container image (scripts/container.sh, slow).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
./scripts/build.sh
./scripts/lint-openapi.sh  # docs/openapi.yaml (npm registry only)
/usr/bin/python3 docker/check-manifests.py "${VOLSEG_BUILD_DIR:-build}/server/volseg-server" "${VOLSEG_BUILD_DIR:-build}/server/volseg-worker"
(cd "${VOLSEG_BUILD_DIR:-build}" && ctest --output-on-failure -j "${VOLSEG_TEST_JOBS:-2}" --timeout 900)
if [ "${1:-}" = --containers ]; then ./scripts/container.sh; fi
