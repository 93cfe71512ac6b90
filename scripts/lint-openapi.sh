#!/usr/bin/env bash
# Lint docs/openapi.yaml with Redocly CLI (pinned in docs/package-lock.json; needs only
# the npm registry) under its recommended-strict rules. scripts/test.sh runs this.
set -euo pipefail
cd "$(dirname "$0")/../docs"
if ! command -v npm >/dev/null; then
  echo "lint-openapi: npm not found (install Node.js >= 20.19 and npm)" >&2
  exit 1
fi
npm ci --no-audit --no-fund --ignore-scripts --loglevel=error
npx --no-install redocly lint --config redocly.yaml openapi.yaml
