#!/usr/bin/env bash
# The main job on bundled real data (UI-PRMD, data/ui-prmd): build a shoulder-abduction and
# a deep-squat template from subjects s01-s08 (correct executions form the template, the
# incorrect ones calibrate the threshold), judge held-out subjects s09-s10, print verdicts
# and feedback, recognise the movement, and write an HTML report with plots into out/.
set -euo pipefail
cd "$(dirname "$0")/.."
cmake --preset release >/dev/null
cmake --build --preset release -j "$(nproc 2>/dev/null || echo 2)" --target kinemo_cli
kinemo=build/release/bin/kinemo
pos=data/ui-prmd/Segmented_Movements/Kinect/Positions
inc=data/ui-prmd/Incorrect_Segmented_Movements/Kinect/Positions
mkdir -p out

for m in m07:uiprmd_m07_shoulder_abduction m01:uiprmd_m01_deep_squat; do
  id=${m%%:*}; spec=actions/${m#*:}.json
  train=()
  for s in s01 s02 s03 s04 s05 s06 s07 s08; do
    train+=("$pos/${id}_${s}_e01_positions.txt.gz" "$pos/${id}_${s}_e02_positions.txt.gz"
            "$inc/${id}_${s}_e01_positions_inc.txt.gz" "$inc/${id}_${s}_e02_positions_inc.txt.gz")
  done
  echo "== template $id from s01-s08 (${#train[@]} recordings)"
  "$kinemo" template build --action "$spec" --out "out/${id}_template.json" "${train[@]}"
  echo "== held-out subjects s09, s10"
  for s in s09 s10; do
    for e in e01 e02; do
      "$kinemo" eval "$pos/${id}_${s}_${e}_positions.txt.gz" --template "out/${id}_template.json" || true
      "$kinemo" eval "$inc/${id}_${s}_${e}_positions_inc.txt.gz" --template "out/${id}_template.json" || true
    done
  done
done

echo "== recognition (which movement is it?)"
"$kinemo" recognize "$inc/m07_s10_e02_positions_inc.txt.gz" --templates out/m01_template.json out/m07_template.json
"$kinemo" recognize "$pos/m01_s09_e01_positions.txt.gz" --templates out/m01_template.json out/m07_template.json

echo "== HTML report with plots"
"$kinemo" eval "$inc/m07_s10_e01_positions_inc.txt.gz" --template out/m07_template.json --report out/m07_s10_e01_inc_report.html
echo "open out/m07_s10_e01_inc_report.html in a browser"
