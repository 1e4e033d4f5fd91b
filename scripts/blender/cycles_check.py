"""Cross-check render_recording.py's ray-cast depth against Blender's own camera and Cycles.

    blender -b --factory-startup -P scripts/blender/cycles_check.py -- --motion MOTION.csv \
        [--distance 2.5] [--angle 30] [--frame 0]

render_recording.py casts its own rays (OpenCV pinhole, fx = fy = 580, principal point at the
image centre) and stores planar depth. This renders the same scene (the metaball body of one
frame, wall, floor) with Cycles through the Blender camera object render_recording.py builds
for the same pose, reads Cycles' Z pass, and reports
  1. whether Cycles' Z is planar depth or distance along the ray (a fronto-parallel plane at
     2 m: planar = 2.000 everywhere, ray distance = 2.43 m in the corners), and
  2. the per-pixel difference between Cycles' depth (converted to planar if needed) and the
     ray-cast depth, over pixels where both see a surface - a check that the camera pose and
     intrinsics written to recording.json are the ones Blender's camera uses.
Also prints the seconds per Cycles frame (1 sample, 1 thread, no denoising).
"""
import argparse
import os
import sys
import time

import numpy as np
import bpy
from mathutils.bvhtree import BVHTree

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import render_recording as rr  # noqa: E402

OUT_DIR = "/tmp/kinemo_cycles_check"


def cycles_depth():
    sc = bpy.context.scene
    sc.render.engine = "CYCLES"
    sc.cycles.device = "CPU"
    sc.cycles.samples = 1
    sc.cycles.use_denoising = False
    sc.cycles.max_bounces = 0
    sc.render.threads_mode = "FIXED"
    sc.render.threads = 1
    sc.render.resolution_x, sc.render.resolution_y = rr.WIDTH, rr.HEIGHT
    sc.render.resolution_percentage = 100
    sc.render.film_transparent = False
    sc.view_layers[0].use_pass_z = True
    sc.view_settings.view_transform = "Raw"  # no display transform on the stored values
    sc.view_settings.look = "None"
    sc.view_settings.exposure = 0.0
    sc.view_settings.gamma = 1.0
    sc.use_nodes = True
    tree = sc.node_tree
    for n in list(tree.nodes):
        tree.nodes.remove(n)
    rl = tree.nodes.new("CompositorNodeRLayers")
    # The Viewer node's image is not filled in background mode: write the Z pass to a
    # 32-bit float OpenEXR with a File Output node and read it back.
    out = tree.nodes.new("CompositorNodeOutputFile")
    out.base_path = OUT_DIR
    out.format.file_format = "OPEN_EXR"
    out.format.color_depth = "32"
    out.format.exr_codec = "NONE"
    out.file_slots[0].path = "z_"
    tree.links.new(rl.outputs["Depth"], out.inputs[0])
    sc.frame_current = 1
    t0 = time.time()
    bpy.ops.render.render(write_still=False)
    secs = time.time() - t0
    path = os.path.join(OUT_DIR, "z_0001.exr")
    img = bpy.data.images.load(path, check_existing=False)
    img.colorspace_settings.name = "Non-Color"
    w, h = img.size
    px = np.array(img.pixels[:], dtype=np.float64).reshape(h, w, img.channels)[:, :, 0]
    bpy.data.images.remove(img)
    os.remove(path)
    return px[::-1].copy(), secs  # Blender images start at the bottom row


def main(argv):
    ap = argparse.ArgumentParser()
    ap.add_argument("--motion", required=True)
    ap.add_argument("--distance", type=float, default=2.5)
    ap.add_argument("--angle", type=float, default=30.0)
    ap.add_argument("--frame", type=int, default=0)
    a = ap.parse_args(argv)
    rr.clear_scene()
    pos, _ = rr.read_motion_csv(a.motion)
    hip, front, left, floor_y = rr.scene_setup(pos)
    R, C = rr.camera_pose(hip, front, left, floor_y, a.distance, a.angle)
    cam = rr.make_camera_object(R, C)
    bpy.context.scene.camera = cam
    vv, uu = np.mgrid[0:rr.HEIGHT, 0:rr.WIDTH].astype(float)

    # 1. plane at 2 m along the camera axis
    plane, _ = rr.make_plane_object("ZTestPlane", C + 2.0 * R[:, 2], R[:, 2], 20.0)
    z, secs = cycles_depth()
    corner, centre = z[0, 0], z[rr.HEIGHT // 2, rr.WIDTH // 2]
    ray_len = 2.0 * np.sqrt(((uu - rr.CX) / rr.FOCAL_PX) ** 2 + ((vv - rr.CY) / rr.FOCAL_PX) ** 2 + 1)
    planar = np.abs(z - 2.0).max() < 1e-3
    along_ray = np.abs(z - ray_len).max() < 1e-3
    print(f"CYCLES plane at 2 m: Z centre {centre:.4f} corner {corner:.4f} -> "
          f"{'planar depth' if planar else 'distance along the ray' if along_ray else 'neither'}"
          f" (max |Z - planar| {np.abs(z - 2.0).max():.2e}, max |Z - ray| {np.abs(z - ray_len).max():.2e})")
    bpy.data.objects.remove(plane)

    # 2. the body of one frame + wall + floor, against the ray cast
    up = np.array([0.0, 1.0, 0.0])
    wall_p = hip - rr.WALL_BEHIND_M * front
    floor_p = np.array([hip[0], floor_y, hip[2]])
    rr.make_plane_object("Wall", wall_p, front, 6.0)
    rr.make_plane_object("Floor", floor_p, up, 8.0)
    body = rr.MetaBody()
    body.build(pos[a.frame])
    verts, tris = body.mesh()
    bvh = BVHTree.FromPolygons(verts.tolist(), tris.tolist())
    bg = rr.plane_depth(R, C, uu, vv, [(front, wall_p), (up, floor_p)])
    ours = rr.render_clean_depth(bvh, verts, R, C, bg)
    z, secs = cycles_depth()
    if not planar and along_ray:
        z = z / np.sqrt(((uu - rr.CX) / rr.FOCAL_PX) ** 2 + ((vv - rr.CY) / rr.FOCAL_PX) ** 2 + 1)
    # Cycles' miss value is huge; the planes are finite quads, ours infinite: compare where
    # both see something nearer than 10 m.
    both = np.isfinite(ours) & (ours < 10) & (z < 10)
    diff = np.abs(z - ours)[both]
    body_px = both & (ours < bg - 1e-6)
    print(f"CYCLES vs ray cast, frame {a.frame}, {a.distance:g} m {a.angle:g} deg: {both.sum()} px; "
          f"median |diff| {1000 * np.median(diff):.2f} mm, 99th pct {1000 * np.percentile(diff, 99):.1f} mm, "
          f"share > 10 mm {100 * np.mean(diff > 0.01):.2f}% (silhouette pixels: the metaball mesh "
          f"is polygonised for the viewport and for the render separately); body pixels "
          f"{body_px.sum()}, median |diff| there {1000 * np.median(np.abs(z - ours)[body_px]):.2f} mm")
    print(f"CYCLES seconds per frame (1 sample, 1 thread): {secs:.2f}")


if __name__ == "__main__":
    main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else [])
