#!/usr/bin/env bash
# Independent depth study (issue 7's target protocol) with Blender-rendered recordings.
#
#   scripts/blender/run_study.sh DATA_DIR OUT_DIR
#
# DATA_DIR: the shared data root (holding ui-prmd/) or the ui-prmd folder itself.
# For each UI-PRMD recording (correct repetition e01 of MOVES x SUBJECTS, first FRAMES
# frames): kinemo convert -> motion.csv (ground truth); one Blender run renders every
# DISTANCES x ANGLES set-up (scripts/blender/render_recording.py); then kinemo lift and
# kinemo fit --mode batch on each, and scripts/blender/evaluate.py against motion.csv.
# Prints the table (evaluate.py --table) and leaves OUT_DIR/results.jsonl.
# Environment overrides: KINEMO, BLENDER, PYTHON, FRAMES, MOVES, SUBJECTS, DISTANCES, ANGLES,
# SEED.
set -euo pipefail
if [[ $# -ne 2 ]]; then
  echo "usage: $0 DATA_DIR OUT_DIR" >&2
  exit 2
fi
data=$1
out=$2
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
KINEMO=${KINEMO:-$root/build/release/bin/kinemo}
BLENDER=${BLENDER:-blender}
PYTHON=${PYTHON:-python3}
FRAMES=${FRAMES:-45}
MOVES=${MOVES:-"m01 m05 m07 m10"}
SUBJECTS=${SUBJECTS:-"s01 s02"}
DISTANCES=${DISTANCES:-"2,2.5,3"}
ANGLES=${ANGLES:-"0,30,60"}
SEED=${SEED:-1}

if [[ -d $data/ui-prmd ]]; then data=$data/ui-prmd; fi
pos_dir=$data/Segmented_Movements/Kinect/Positions
[[ -d $pos_dir ]] || { echo "no $pos_dir" >&2; exit 1; }
[[ -x $KINEMO ]] || { echo "no kinemo binary at $KINEMO (build kinemo_cli)" >&2; exit 1; }
mkdir -p "$out"
results=$out/results.jsonl
: > "$results"

for m in $MOVES; do
  for s in $SUBJECTS; do
    rec=${m}_${s}_e01
    src=$pos_dir/${rec}_positions.txt.gz
    [[ -f $src ]] || { echo "missing $src" >&2; exit 1; }
    dir=$out/$rec
    mkdir -p "$dir"
    "$KINEMO" convert "$src" "$dir/motion.csv" > "$dir/convert.log" 2>&1
    t0=$(date +%s.%N)
    "$BLENDER" -b --factory-startup -P "$here/render_recording.py" -- \
      --motion "$dir/motion.csv" --out "$dir/renders" --distance "$DISTANCES" \
      --angle "$ANGLES" --frames "$FRAMES" --seed "$SEED" > "$dir/render.log" 2>&1 ||
      { echo "render failed for $rec, see $dir/render.log" >&2; exit 1; }
    t1=$(date +%s.%N)
    grep -E "^(RENDER|SURFACE_DIST_MM)" "$dir/render.log" | sed "s/^/$rec /"
    echo "$rec render wall time $(echo "$t1 - $t0" | bc) s"
    for setup in "$dir"/renders/d*_a*; do
      name=$(basename "$setup")
      d=${name#d}; d=${d%%_a*}
      a=${name##*_a}
      for method in lift fit; do
        pred=$setup/$method.csv
        if [[ $method == lift ]]; then
          "$KINEMO" lift "$setup" "$pred" > "$setup/$method.log" 2>&1 ||
            { echo "kinemo lift failed on $setup (see $setup/$method.log)" >&2; continue; }
        else
          "$KINEMO" fit "$setup" "$pred" --mode batch > "$setup/$method.log" 2>&1 ||
            { echo "kinemo fit failed on $setup (see $setup/$method.log)" >&2; continue; }
        fi
        json=$("$PYTHON" "$here/evaluate.py" "$pred" "$dir/motion.csv" --json)
        echo "{\"recording\": \"$rec\", \"distance\": $d, \"angle\": $a, \"method\": \"$method\", ${json#\{}" >> "$results"
      done
    done
  done
done
"$PYTHON" "$here/evaluate.py" --table "$results"
