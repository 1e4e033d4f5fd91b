#!/usr/bin/env bash
# Builds the libFuzzer targets (fuzz preset, clang) and runs each for a bounded number of
# inputs, seeded from the bundled sample files. Usage: scripts/fuzz.sh [runs per target]
set -euo pipefail
cd "$(dirname "$0")/.."
runs="${1:-20000}"
shopt -s nullglob
sources=(fuzz/*_fuzzer.cc)
[ ${#sources[@]} -gt 0 ] || { echo "no fuzzers"; exit 0; }
cmake --preset fuzz >/dev/null
targets=()
for source in "${sources[@]}"; do targets+=("$(basename "$source" .cc)"); done
# Only the fuzzers and what they link (kinemo::io, kinemo::core), not every module.
cmake --build --preset fuzz -j "$(nproc 2>/dev/null || echo 2)" --target "${targets[@]}"
for source in "${sources[@]}"; do
  name="$(basename "$source" .cc)"
  corpus="build/fuzz/corpus/$name"
  mkdir -p "$corpus"
  seeds="fuzz/seeds/${name%_fuzzer}"
  [ -d "$seeds" ] && cp -n "$seeds"/* "$corpus"/ 2>/dev/null || true
  echo "== $name ($runs runs)"
  build/fuzz/fuzz/"$name" -runs="$runs" -max_len=65536 -rss_limit_mb=2048 -timeout=10 "$corpus"
done
