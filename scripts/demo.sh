#!/usr/bin/env bash
# The main job on bundled real data: build kinemo, then describe and convert a UI-PRMD
# recording. (Replaced by the exercise evaluation once the eval module lands.)
set -euo pipefail
cd "$(dirname "$0")/.."
cmake --preset release >/dev/null
cmake --build --preset release -j "$(nproc 2>/dev/null || echo 2)" --target kinemo_cli
kinemo=build/release/bin/kinemo
sample=data/ui-prmd/Segmented_Movements/Kinect/Positions/m07_s01_e01_positions.txt.gz
mkdir -p out
"$kinemo" info "$sample"
"$kinemo" convert "$sample" out/m07_s01_e01.csv
