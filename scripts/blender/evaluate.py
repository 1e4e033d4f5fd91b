#!/usr/bin/env python3
"""MPJPE (mm) over kinemo's 16 core joints between a lifted/fitted CSV and the ground truth.

    python3 scripts/blender/evaluate.py PRED.csv TRUTH.csv [--json] [--per-joint] [--only-where CSV]
    python3 scripts/blender/evaluate.py --table OUT_DIR/results.jsonl   (run_study.sh's table)

Both files are kinemo native CSV (docs/FORMATS.md: frame,time_s,<joint>_x,_y,_z[,_c],
metres). Frames are matched by the `frame` column. A joint counts as present when x, y, z are
finite and its confidence column (if any) is > 0. MPJPE is the mean Euclidean distance over
the (frame, core joint) pairs present in both; `share` = those pairs / the pairs present in
the truth. Pure python (no numpy needed).

Core-joint mapping: kinemo's GuessCoreMapping (src/core/layout.cc) applied to uiprmd22 gives
pelvis=waist, spine=spine, neck=neck, head=head, shoulders=*_upper_arm, elbows=*_forearm,
wrists=*_hand, hips=*_upper_leg, knees=*_lower_leg, ankles=*_foot. Files already in core16
names are read directly.
"""
import argparse
import json
import math
import sys

CORE = ["pelvis", "spine", "neck", "head", "left_shoulder", "right_shoulder", "left_elbow",
        "right_elbow", "left_wrist", "right_wrist", "left_hip", "right_hip", "left_knee",
        "right_knee", "left_ankle", "right_ankle"]
UIPRMD22_CORE = ["waist", "spine", "neck", "head", "left_upper_arm", "right_upper_arm",
                 "left_forearm", "right_forearm", "left_hand", "right_hand", "left_upper_leg",
                 "right_upper_leg", "left_lower_leg", "right_lower_leg", "left_foot", "right_foot"]


def read_core(path):
    with open(path) as f:
        header = f.readline().strip().split(",")
        cols = {n: i for i, n in enumerate(header)}
        if all(n + "_x" in cols for n in UIPRMD22_CORE):
            names = UIPRMD22_CORE
        elif all(n + "_x" in cols for n in CORE):
            names = CORE
        else:
            sys.exit(f"{path}: neither uiprmd22 nor core16 joint columns")
        frames = {}
        for line in f:
            row = line.rstrip("\n").split(",")
            if len(row) < 2:
                continue
            key = int(float(row[cols["frame"]])) if "frame" in cols else len(frames)
            joints = []
            for n in names:
                try:
                    p = tuple(float(row[cols[f"{n}_{a}"]]) for a in "xyz")
                except (ValueError, IndexError):
                    p = None
                if p is not None and not all(math.isfinite(v) for v in p):
                    p = None
                if p is not None and n + "_c" in cols:
                    c = row[cols[n + "_c"]]
                    if c == "" or float(c) <= 0:
                        p = None
                joints.append(p)
            frames[key] = joints
    return frames


def evaluate(pred_path, truth_path, only_where=None):
    """only_where: a third CSV; only the (frame, joint) pairs it has count (e.g. the fit's
    error on the joints the lifter produced)."""
    pred, truth = read_core(pred_path), read_core(truth_path)
    mask = read_core(only_where) if only_where else None
    per_joint = [[0.0, 0] for _ in CORE]
    n_truth = 0
    for key, tj in truth.items():
        if key not in pred:
            continue
        for j, (a, b) in enumerate(zip(pred[key], tj)):
            if b is None:
                continue
            if mask is not None and (key not in mask or mask[key][j] is None):
                continue
            n_truth += 1
            if a is not None:
                per_joint[j][0] += math.dist(a, b)
                per_joint[j][1] += 1
    n = sum(c for _, c in per_joint)
    total = sum(s for s, _ in per_joint)
    return {"mpjpe_mm": 1000 * total / n if n else float("nan"),
            "share": n / n_truth if n_truth else 0.0, "pairs": n, "truth_pairs": n_truth,
            "sum_m": total,
            "per_joint_mm": {CORE[j]: (1000 * s / c if c else None)
                             for j, (s, c) in enumerate(per_joint)},
            "per_joint_sum_m": [s for s, _ in per_joint], "per_joint_pairs": [c for _, c in per_joint]}


def table(path):
    """Summarise run_study.sh's results.jsonl: one row per set-up, per distance, per angle,
    pooled; MPJPE pooled over joint-frames (sum of errors / pairs), share = pairs / truth."""
    rows = [json.loads(line) for line in open(path) if line.strip()]
    order = ["lift", "fit", "fit@lift"]
    labels = {"lift": "lift", "fit": "lift + fit", "fit@lift": "fit, lifted joints"}
    methods = sorted({r["method"] for r in rows}, key=order.index)

    def pooled(sel):
        out = []
        for m in methods:
            rs = [r for r in sel if r["method"] == m]
            n = sum(r["pairs"] for r in rs)
            nt = sum(r["truth_pairs"] for r in rs)
            s = sum(r["sum_m"] for r in rs)
            out.append(f"{1000 * s / n:7.1f} ({100 * n / nt:5.1f}%)" if n else "      -        ")
        return " | ".join(out)

    recs = sorted({r["recording"] for r in rows})
    print(f"{len(recs)} recordings: {' '.join(recs)}")
    print("MPJPE mm over the 16 core joints (share of truth joint-frames produced)")
    print(f"{'set-up':16s} | " + " | ".join(f"{labels[m]:15s}" for m in methods))
    groups = sorted({(r["distance"], r["angle"]) for r in rows})
    for d, a in groups:
        print(f"{f'{d:g} m, {a:g} deg':16s} | " +
              pooled([r for r in rows if (r["distance"], r["angle"]) == (d, a)]))
    for d in sorted({g[0] for g in groups}):
        print(f"{f'{d:g} m, all':16s} | " + pooled([r for r in rows if r["distance"] == d]))
    for a in sorted({g[1] for g in groups}):
        print(f"{f'all, {a:g} deg':16s} | " + pooled([r for r in rows if r["angle"] == a]))
    print(f"{'pooled':16s} | " + pooled(rows))
    print("per recording (pooled over set-ups):")
    for rec in recs:
        print(f"{rec:16s} | " + pooled([r for r in rows if r["recording"] == rec]))
    if all("per_joint_pairs" in r for r in rows):
        print("per core joint (pooled over everything):")
        for j, name in enumerate(CORE):
            cells = []
            for m in methods:
                rs = [r for r in rows if r["method"] == m]
                n = sum(r["per_joint_pairs"][j] for r in rs)
                s = sum(r["per_joint_sum_m"][j] for r in rs)
                cells.append(f"{1000 * s / n:7.1f} ({n:5d})    " if n else "      -        ")
            print(f"{name:16s} | " + " | ".join(cells))


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--table":
        table(sys.argv[2])
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("pred")
    ap.add_argument("truth")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--per-joint", action="store_true")
    ap.add_argument("--only-where", metavar="CSV",
                    help="count only the (frame, joint) pairs present in this CSV too")
    a = ap.parse_args()
    r = evaluate(a.pred, a.truth, a.only_where)
    if a.json:
        print(json.dumps(r))
        return
    print(f"MPJPE {r['mpjpe_mm']:.1f} mm over {r['pairs']} joint-frames, share "
          f"{100 * r['share']:.1f}% of {r['truth_pairs']}")
    if a.per_joint:
        for k, v in r["per_joint_mm"].items():
            print(f"  {k:15s} {'-' if v is None else f'{v:.1f}'}")


if __name__ == "__main__":
    main()
