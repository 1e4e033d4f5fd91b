#!/usr/bin/env bash
# The whole test suite: configure + build the release preset, run every CTest test
# (unit, integration, server on loopback, browser test in headless chromium).
# Usage: scripts/test.sh [preset]   (default: release; CI also runs: asan)
set -euo pipefail
cd "$(dirname "$0")/.."
preset="${1:-release}"
jobs="$(nproc 2>/dev/null || echo 2)"
if [ -f web/package.json ] && [ "$preset" = release ]; then
  scripts/build-web.sh
fi
cmake --preset "$preset" >/dev/null
cmake --build --preset "$preset" -j "$jobs"
ctest --preset "$preset" -j "$jobs" --timeout 900
