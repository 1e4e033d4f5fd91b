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
# "lift + fit" is scored on every joint-frame of the truth the fit produced (the fit fills
# joints the lifter left missing, e.g. out of view at 2 m); "fit, lifted joints" only on the
# pairs the lifter produced, for a like-for-like comparison with "lift".
# Environment overrides: KINEMO, BLENDER, PYTHON, FRAMES, MOVES, SUBJECTS, DISTANCES, ANGLES,
# SEED, OCCLUSION (depth = the task's rule, default; part = render_recording.py's variant);
# REUSE=1 keeps renders a previous run completed (OUT_DIR/<rec>/renders/.done).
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
OCCLUSION=${OCCLUSION:-depth}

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
    if [[ ${REUSE:-0} == 1 && -f $dir/renders/.done ]]; then
      echo "$rec: reusing $dir/renders (REUSE=1)"
    else
      rm -rf "$dir/renders"
      "$BLENDER" -b --factory-startup -P "$here/render_recording.py" -- \
        --motion "$dir/motion.csv" --out "$dir/renders" --distance "$DISTANCES" \
        --angle "$ANGLES" --frames "$FRAMES" --seed "$SEED" --occlusion "$OCCLUSION" > "$dir/render.log" 2>&1 ||
        { echo "render failed for $rec, see $dir/render.log" >&2; exit 1; }
      touch "$dir/renders/.done"
    fi
    t1=$(date +%s.%N)
    grep -E "^(RENDER|SETUP|SURFACE_OFFSET_MM)" "$dir/render.log" | sed "s/^/$rec /"
    echo "$rec render wall time $(echo "$t1 - $t0" | bc) s"
    for setup in "$dir"/renders/d*_a*; do
      name=$(basename "$setup")
      d=${name#d}; d=${d%%_a*}
      a=${name##*_a}
      for method in lift fit; do
        pred=$setup/$method.csv
        rm -f "$pred"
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
      # the fit scored only where the lifter produced a joint (same pairs as "lift")
      if [[ -f $setup/fit.csv && -f $setup/lift.csv ]]; then
        json=$("$PYTHON" "$here/evaluate.py" "$setup/fit.csv" "$dir/motion.csv" --json --only-where "$setup/lift.csv")
        echo "{\"recording\": \"$rec\", \"distance\": $d, \"angle\": $a, \"method\": \"fit@lift\", ${json#\{}" >> "$results"
      fi
    done
  done
done
"$PYTHON" "$here/evaluate.py" --table "$results"
