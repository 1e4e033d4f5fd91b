"""Measure the metaball body render_recording.py builds (blending makes it larger than the
nominal radii): trunk breadth/depth at the hip (waist joint), spine and chest heights, and the
nearest surface of the limb families to the shoulder, hip, knee and elbow joints.

    blender -b --factory-startup -P scripts/blender/measure_body.py -- MOTION.csv [FRAME]
"""
import os
import sys

import numpy as np
import bpy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import render_recording as rr  # noqa: E402

argv = sys.argv[sys.argv.index("--") + 1:]
pos, _ = rr.read_motion_csv(argv[0])
frame = int(argv[1]) if len(argv) > 1 else 0
p = pos[frame]
body = rr.MetaBody()
body.build(p)
body.mesh()
dg = bpy.context.evaluated_depsgraph_get()


def family_verts(name):
    me = body.objs[name].evaluated_get(dg).to_mesh()
    return np.array([v.co[:] for v in me.vertices])


trunk = family_verts("BodyTrunk")
up = rr.normalise(p[rr.J["neck"]] - p[rr.J["waist"]])
left = rr.normalise((p[rr.J["left_upper_leg"]] - p[rr.J["right_upper_leg"]]) -
                    up * ((p[rr.J["left_upper_leg"]] - p[rr.J["right_upper_leg"]]) @ up))
front = np.cross(left, up)
for name in ["waist", "spine", "chest"]:
    c = p[rr.J[name]]
    sl = trunk[np.abs((trunk - c) @ up) < 0.01]
    print(f"BODY trunk at {name}: breadth {np.ptp(sl @ left):.3f} m, depth {np.ptp(sl @ front):.3f} m,"
          f" front of the surface {((sl - c) @ front).max():.3f} m ahead of the joint")
for fam, j in [("ArmLeft", "left_upper_arm"), ("ArmLeft", "left_forearm"),
               ("LegLeft", "left_upper_leg"), ("LegLeft", "left_lower_leg"), ("LegLeft", "left_foot")]:
    v = family_verts(fam)
    print(f"BODY nearest {fam} surface to {j}: {np.linalg.norm(v - p[rr.J[j]], axis=1).min():.3f} m")
