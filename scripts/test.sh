#!/usr/bin/env bash
# Install what is missing, build, and run every test (the CI entry point: .ci/run calls this).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
./scripts/build.sh
./scripts/lint-openapi.sh  # docs/openapi.yaml (npm registry only)
cd "${VOLSEG_BUILD_DIR:-build}"
ctest --output-on-failure -j "${VOLSEG_TEST_JOBS:-2}" --timeout 900
