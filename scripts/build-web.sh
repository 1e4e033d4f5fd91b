#!/usr/bin/env bash
# Builds the web coach (web/) with npm into web/dist, served by `kinemo serve`.
set -euo pipefail
cd "$(dirname "$0")/../web"
if [ ! -d node_modules ] || [ package-lock.json -nt node_modules ]; then
  npm ci --no-audit --no-fund --loglevel=error
fi
npm run build --silent
