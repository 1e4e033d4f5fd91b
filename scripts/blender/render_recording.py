"""Render a kinemo recording folder (depth PNG + OpenPose keypoints) with Blender.

An independent check of kinemo's depth pipeline (issue 7's target protocol): the body is
built in Blender from metaballs around the joints of a real motion, not by kinemo's own
simulator, and the depth a Kinect v1 would see is ray cast from the evaluated surface.

Run:
    blender -b --factory-startup -P scripts/blender/render_recording.py -- \
        --motion MOTION.csv --out REC_DIR --distance 2.5 --angle 30 [--frames N] [--seed S]
    (--distance and --angle also take comma lists, e.g. "2,2.5,3" and "0,30,60": the body is
    then built once per frame and every camera set-up is written to REC_DIR/d<D>_a<A>.)
    blender -b --factory-startup -P scripts/blender/render_recording.py -- --self-test

MOTION.csv: kinemo's native CSV (docs/FORMATS.md): frame,time_s,<joint>_x,_y,_z[,_c], metres,
+Y up, layout uiprmd22 (`kinemo convert mXX_sYY_eZZ_positions.txt.gz motion.csv`).

Body (all choices below are ASSUMED typical-adult values, not transcribed from a table; their
magnitudes were chosen to be in the range of adult anthropometric surveys such as ANSUR II
2012 (Gordon et al. 2014, NATICK/TR-15/007) but no item was looked up; the same body is used
for every subject, only its joints move):
  - Blender metaballs, one family per part group (trunk+neck+head, each arm with its hand,
    each leg with its foot), so a limb does not blend into the trunk when it passes close;
    inside a family elements blend into one smooth surface (joints swell a little, see
    MEASURED below).
  - A metaball element of radius R (threshold 0.6, stiffness 2) has its isolated surface at
    0.575 R (measured in Blender 3.4 with a single ball and a capsule: 0.57495 R), so every
    element's radius is the wanted surface radius / SURFACE_PER_RADIUS.
  - Surface radii / semi-axes (m): see BODY_* constants.
Camera: Kinect v1 depth geometry, 640x480, fx = fy = 580 px, principal point at the image
centre ((W-1)/2, (H-1)/2 with pixel (0,0) the centre of the top-left pixel), no distortion;
--distance metres horizontally from the mean hip centre, --angle degrees about the vertical
(0 = in front of the subject, positive = towards the subject's left), 1.0 m above the floor,
looking at the mean hip centre.
Depth: each pixel's ray (through the pixel centre) is cast against the evaluated body mesh
(mathutils.bvhtree); wall and floor are planes intersected exactly (their Blender objects
exist in the scene; --self-test checks the analytic planes against a BVH ray cast of those
objects and the planar-depth conversion against a plane at a known distance). Depth stored
is along the camera z axis (planar), not along the ray.
Noise (numpy), Kinect v1 structured light:
  - disparity d = f b / z (f = 580 px, b = 0.075 m), Gaussian noise on d with
    sigma_d = 1.425e-3 f b, which gives sigma_z = 1.425e-3 z^2 (Khoshelham & Elberink 2012,
    Sensors 12(2):1437, their eq. for the Kinect's depth random error), then d quantised to
    1/8 px (Kinect v1 disparity sub-pixel step; also Khoshelham & Elberink); note that their
    measured sigma already contains quantisation, so adding both is slightly pessimistic.
  - dropouts: pixels within EDGE_BAND_PX of a depth discontinuity (> EDGE_JUMP_M between
    4-neighbours) dropped with probability EDGE_DROP_P; RANDOM_DROP_P of all pixels dropped;
    depth outside [0.5, 6] m dropped (Kinect v1 operating range).
  - 16-bit grayscale PNG, millimetres, 0 = none (written with zlib + struct).
Keypoints: every joint projected; Gaussian pixel noise sigma = 580 * 0.02 / z per axis (2 cm
at the joint's depth); a joint whose clean rendered depth at its pixel is more than
OCCLUSION_MARGIN_M in front of the joint is occluded (confidence x 0.35, noise x 2.5);
others confidence uniform in [0.6, 0.95]; 2% missed (confidence 0); joints projecting
outside the image are absent (0, 0, 0). OpenPose JSON, one person.
"""

import argparse
import json
import math
import os
import struct
import sys
import time
import zlib

import numpy as np

try:
    import bpy
    from mathutils import Matrix, Vector
    from mathutils.bvhtree import BVHTree
except ImportError:  # the PNG helpers are importable without Blender
    bpy = None

# ---- camera (Kinect v1 depth camera) ------------------------------------------------------
WIDTH, HEIGHT = 640, 480
FOCAL_PX = 580.0
CX, CY = (WIDTH - 1) / 2.0, (HEIGHT - 1) / 2.0
BASELINE_M = 0.075            # Kinect v1 projector-camera baseline
CAMERA_HEIGHT_M = 1.0         # above the floor (task protocol)
WALL_BEHIND_M = 1.0           # wall plane this far behind the mean hip centre

# ---- noise ------------------------------------------------------------------------------
KINECT_SIGMA_COEFF = 1.425e-3  # sigma_z = c z^2, Khoshelham & Elberink 2012
DISPARITY_STEP_PX = 1.0 / 8.0
RANGE_MIN_M, RANGE_MAX_M = 0.5, 6.0
EDGE_JUMP_M = 0.10            # assumed: a jump this large between neighbours is an edge
EDGE_BAND_PX = 1              # assumed: edge pixels and their 8-neighbours are at risk
EDGE_DROP_P = 0.5             # assumed
RANDOM_DROP_P = 0.003         # assumed: "a few random dropouts"

# ---- keypoints --------------------------------------------------------------------------
KEYPOINT_NOISE_M = 0.02
OCCLUSION_MARGIN_M = 0.15
OCCLUDED_CONF_FACTOR = 0.35
OCCLUDED_NOISE_FACTOR = 2.5
CONF_RANGE = (0.6, 0.95)
MISS_P = 0.02

# ---- body (surface radii / semi-axes in metres; ASSUMED, see header) -----------------------
SURFACE_PER_RADIUS = 0.575    # measured: isolated metaball surface / element radius
METABALL_THRESHOLD = 0.6
METABALL_STIFFNESS = 2.0
METABALL_RESOLUTION_M = 0.015
BODY_PELVIS = (0.170, 0.115, 0.110)   # half breadth, half height, half depth
BODY_ABDOMEN = (0.150, 0.130, 0.105)
BODY_WAIST = (0.140, 0.090, 0.100)    # between abdomen and pelvis (no pinch)
BODY_CHEST = (0.160, 0.140, 0.115)
CHEST_CENTRE_TOWARDS_SPINE = 0.45    # assumed: UI-PRMD "chest" sits at the neck base
BODY_SHOULDER_BAR_R = 0.055           # across the shoulders, inside the trunk family
BODY_NECK_R = 0.055
BODY_HEAD = (0.078, 0.110, 0.098)     # half breadth, half height, half length
BODY_UPPER_ARM_R = 0.045
BODY_FOREARM_R = (0.040, 0.030)       # proximal half, distal half
BODY_HAND_R = 0.028
BODY_HAND_LEN_M = 0.12                # beyond the hand joint, along the forearm
BODY_THIGH_R = (0.085, 0.065)
BODY_SHANK_R = (0.055, 0.040)
BODY_FOOT_R = 0.035

# uiprmd22 joint indices (src/core/layout.cc)
J = {n: i for i, n in enumerate([
    "waist", "spine", "chest", "neck", "head", "head_tip", "left_collar", "left_upper_arm",
    "left_forearm", "left_hand", "right_collar", "right_upper_arm", "right_forearm",
    "right_hand", "left_upper_leg", "left_lower_leg", "left_foot", "left_leg_toes",
    "right_upper_leg", "right_lower_leg", "right_foot", "right_leg_toes"])}
JOINT_NAMES = sorted(J, key=J.get)


# ---- I/O --------------------------------------------------------------------------------
def read_motion_csv(path):
    with open(path) as f:
        header = f.readline().strip().split(",")
        rows = [line.strip().split(",") for line in f if line.strip()]
    cols = {name: i for i, name in enumerate(header)}
    missing = [n for n in JOINT_NAMES if n + "_x" not in cols]
    if missing:
        raise SystemExit(f"{path}: not a uiprmd22 motion CSV (missing columns for {missing})")
    pos = np.full((len(rows), len(JOINT_NAMES), 3), np.nan)
    for t, row in enumerate(rows):
        for j, name in enumerate(JOINT_NAMES):
            for k, ax in enumerate("xyz"):
                v = row[cols[f"{name}_{ax}"]]
                pos[t, j, k] = float(v) if v not in ("", "nan") else np.nan
    rate = 30.0
    if len(rows) > 1 and "time_s" in cols:
        dt = float(rows[1][cols["time_s"]]) - float(rows[0][cols["time_s"]])
        if dt > 0:
            rate = 1.0 / dt
    return pos, rate


def write_png16(path, img_u16):
    """16-bit grayscale PNG (big-endian samples, filter 0), exact."""
    h, w = img_u16.shape
    raw = b"".join(b"\x00" + img_u16[r].astype(">u2").tobytes() for r in range(h))

    def chunk(tag, data):
        c = struct.pack(">I", len(data)) + tag + data
        return c + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", w, h, 16, 0, 0, 0, 0)
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) +
                chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))


def read_png16(path):
    """Reader for what write_png16 writes (filter 0 only), for the round-trip check."""
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, w, h = 8, b"", 0, 0
    while pos < len(data):
        n = struct.unpack(">I", data[pos:pos + 4])[0]
        tag, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        if tag == b"IHDR":
            w, h, depth, ctype = struct.unpack(">IIBB", body[:10])
            assert depth == 16 and ctype == 0
        elif tag == b"IDAT":
            idat += body
        pos += 12 + n
    raw = zlib.decompress(idat)
    stride = 1 + 2 * w
    rows = [raw[r * stride:(r + 1) * stride] for r in range(h)]
    assert all(r[0] == 0 for r in rows)
    return np.frombuffer(b"".join(r[1:] for r in rows), dtype=">u2").reshape(h, w).astype(np.uint16)


# ---- geometry ---------------------------------------------------------------------------
def normalise(v):
    n = np.linalg.norm(v)
    return v / n if n > 1e-12 else v


def scene_setup(pos):
    """Mean hip centre, subject's front/left (horizontal), floor height."""
    up = np.array([0.0, 1.0, 0.0])
    hips = 0.5 * (pos[:, J["left_upper_leg"]] + pos[:, J["right_upper_leg"]])
    hip_centre = np.nanmean(hips, axis=0)
    left = np.nanmean(pos[:, J["left_upper_leg"]] - pos[:, J["right_upper_leg"]], axis=0) + \
        np.nanmean(pos[:, J["left_upper_arm"]] - pos[:, J["right_upper_arm"]], axis=0)
    left[1] = 0.0
    left = normalise(left)
    front = np.cross(left, up)  # right-handed, +Y up: front = left x up
    toes = np.concatenate([pos[:, J["left_leg_toes"], 1], pos[:, J["right_leg_toes"], 1],
                           pos[:, J["left_foot"], 1], pos[:, J["right_foot"], 1]])
    floor_y = float(np.nanmin(toes)) - BODY_FOOT_R
    return hip_centre, front, left, floor_y


def camera_pose(hip_centre, front, left, floor_y, distance, angle_deg):
    """camera_to_world (OpenCV axes): returns R (columns = camera x, y, z in world) and C."""
    up = np.array([0.0, 1.0, 0.0])
    a = math.radians(angle_deg)
    direction = math.cos(a) * front + math.sin(a) * left  # from subject towards camera
    centre = hip_centre + distance * direction
    centre[1] = floor_y + CAMERA_HEIGHT_M
    z = normalise(hip_centre - centre)
    x = normalise(np.cross(z, up))   # image right
    y = np.cross(z, x)               # image down
    return np.stack([x, y, z], axis=1), centre


def pixel_rays(R, us, vs):
    d_cam = np.stack([(us - CX) / FOCAL_PX, (vs - CY) / FOCAL_PX, np.ones_like(us)], axis=-1)
    return d_cam @ R.T  # world directions with unit camera-z component


def plane_depth(R, C, us, vs, planes):
    """Planar depth of the nearest plane hit per pixel (inf = none); planes = [(n, p0)]."""
    d = pixel_rays(R, us, vs)
    best = np.full(us.shape, np.inf)
    for n, p0 in planes:
        denom = d @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((p0 - C) @ n) / denom
        ok = (t > 0) & np.isfinite(t)
        best = np.where(ok & (t < best), t, best)  # t is the camera-z depth (d has z = 1)
    return best


# ---- Blender body ----------------------------------------------------------------------
class MetaBody:
    FAMILIES = ["BodyTrunk", "ArmLeft", "ArmRight", "LegLeft", "LegRight"]

    def __init__(self):
        self.objs, self.mbs = {}, {}
        for name in self.FAMILIES:
            mb = bpy.data.metaballs.new(name)
            mb.resolution = METABALL_RESOLUTION_M
            mb.render_resolution = METABALL_RESOLUTION_M
            mb.threshold = METABALL_THRESHOLD
            ob = bpy.data.objects.new(name, mb)
            bpy.context.scene.collection.objects.link(ob)
            self.objs[name], self.mbs[name] = ob, mb

    @staticmethod
    def _quat_from_axes(x, y, z):
        m = Matrix(((x[0], y[0], z[0]), (x[1], y[1], z[1]), (x[2], y[2], z[2])))
        return m.to_quaternion()

    def _add(self, fam, kind, centre, radius_surface, axes=None, half_len=0.0, semi=None):
        e = self.mbs[fam].elements.new()
        e.stiffness = METABALL_STIFFNESS
        e.co = Vector(centre)
        if kind == "capsule":
            e.type = "CAPSULE"
            e.radius = radius_surface / SURFACE_PER_RADIUS
            e.size_x = half_len
        else:  # ellipsoid: semi-axis_i = SURFACE_PER_RADIUS * radius * size_i
            e.type = "ELLIPSOID"
            e.radius = 1.0
            e.size_x, e.size_y, e.size_z = (s / SURFACE_PER_RADIUS for s in semi)
        if axes is not None:
            e.rotation = self._quat_from_axes(*axes)

    def _capsule(self, fam, a, b, r):
        a, b = np.asarray(a), np.asarray(b)
        axis = b - a
        length = np.linalg.norm(axis)
        x = normalise(axis) if length > 1e-9 else np.array([1.0, 0.0, 0.0])
        helper = np.array([0.0, 1.0, 0.0]) if abs(x[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
        y = normalise(np.cross(helper, x))
        z = np.cross(x, y)
        self._add(fam, "capsule", 0.5 * (a + b), r, axes=(x, y, z), half_len=0.5 * length)

    def build(self, p):
        for mb in self.mbs.values():
            mb.elements.clear()
        up_t = normalise(p[J["neck"]] - p[J["waist"]])
        left_t = (p[J["left_upper_leg"]] - p[J["right_upper_leg"]]) + \
            (p[J["left_upper_arm"]] - p[J["right_upper_arm"]])
        left_t = normalise(left_t - up_t * (left_t @ up_t))
        front_t = np.cross(left_t, up_t)
        axes = (left_t, up_t, front_t)
        hipc = 0.5 * (p[J["left_upper_leg"]] + p[J["right_upper_leg"]])
        t = "BodyTrunk"
        self._add(t, "ell", 0.5 * (hipc + p[J["waist"]]), 0, axes=axes, semi=BODY_PELVIS)
        self._add(t, "ell", p[J["spine"]], 0, axes=axes, semi=BODY_ABDOMEN)
        self._add(t, "ell", 0.5 * (p[J["spine"]] + p[J["waist"]]), 0, axes=axes, semi=BODY_WAIST)
        self._add(t, "ell", p[J["chest"]] + CHEST_CENTRE_TOWARDS_SPINE * (p[J["spine"]] - p[J["chest"]]),
                  0, axes=axes, semi=BODY_CHEST)
        self._capsule(t, p[J["left_upper_arm"]], p[J["right_upper_arm"]], BODY_SHOULDER_BAR_R)
        self._capsule(t, p[J["chest"]], p[J["neck"]], BODY_NECK_R)
        self._capsule(t, p[J["neck"]], p[J["head"]], BODY_NECK_R)
        up_h = normalise(p[J["head_tip"]] - p[J["neck"]])
        left_h = normalise(left_t - up_h * (left_t @ up_h))
        # UI-PRMD's "head" sits at the upper neck (6 cm above "neck"); "head_tip" is ~14 cm
        # above it, where Kinect v2 puts its head joint (the skull's centre): the skull is
        # centred there (read off the data: shoulders ~1.33 m, head_tip ~1.54 m, s01).
        self._capsule(t, p[J["head"]], p[J["head_tip"]], BODY_NECK_R)
        self._add(t, "ell", p[J["head_tip"]], 0, axes=(left_h, up_h, np.cross(left_h, up_h)),
                  semi=BODY_HEAD)
        for side, fam_a, fam_l in (("left", "ArmLeft", "LegLeft"), ("right", "ArmRight", "LegRight")):
            sh, el, wr = (p[J[f"{side}_{n}"]] for n in ("upper_arm", "forearm", "hand"))
            self._capsule(fam_a, sh, el, BODY_UPPER_ARM_R)
            mid = 0.5 * (el + wr)
            self._capsule(fam_a, el, mid, BODY_FOREARM_R[0])
            self._capsule(fam_a, mid, wr, BODY_FOREARM_R[1])
            self._capsule(fam_a, wr, wr + BODY_HAND_LEN_M * normalise(wr - el), BODY_HAND_R)
            hp, kn, an, to = (p[J[f"{side}_{n}"]] for n in ("upper_leg", "lower_leg", "foot", "leg_toes"))
            mid = 0.5 * (hp + kn)
            self._capsule(fam_l, hp, mid, BODY_THIGH_R[0])
            self._capsule(fam_l, mid, kn, BODY_THIGH_R[1])
            mid = 0.5 * (kn + an)
            self._capsule(fam_l, kn, mid, BODY_SHANK_R[0])
            self._capsule(fam_l, mid, an, BODY_SHANK_R[1])
            self._capsule(fam_l, an, to, BODY_FOOT_R)

    def mesh(self):
        """World-space vertices (N,3) and triangles (M,3) of the evaluated surface."""
        dg = bpy.context.evaluated_depsgraph_get()
        dg.update()
        verts, tris, offset = [], [], 0
        for name in self.FAMILIES:
            ob = self.objs[name].evaluated_get(dg)
            me = ob.to_mesh()
            me.calc_loop_triangles()
            v = np.empty(len(me.vertices) * 3)
            me.vertices.foreach_get("co", v)
            tr = np.empty(len(me.loop_triangles) * 3, dtype=np.int64)
            me.loop_triangles.foreach_get("vertices", tr)
            ob.to_mesh_clear()
            verts.append(v.reshape(-1, 3))
            tris.append(tr.reshape(-1, 3) + offset)
            offset += len(verts[-1])
        # first triangle index of each family, to tell which part a ray hit
        self.family_start = np.cumsum([0] + [len(t) for t in tris])
        return np.concatenate(verts), np.concatenate(tris)

    def family_of_face(self, face_index):
        return self.FAMILIES[int(np.searchsorted(self.family_start, face_index, side="right")) - 1]


def clear_scene():
    """--factory-startup opens with a cube, a light and a camera: remove them (the ray cast
    never sees them, but Cycles in cycles_check.py would: the cube sits at the origin)."""
    for ob in list(bpy.data.objects):
        bpy.data.objects.remove(ob, do_unlink=True)


def make_plane_object(name, centre, n, size):
    n = normalise(np.asarray(n, float))
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    a = normalise(np.cross(n, helper))
    b = np.cross(n, a)
    corners = [centre + size * (sa * a + sb * b) for sa, sb in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    me = bpy.data.meshes.new(name)
    me.from_pydata([tuple(c) for c in corners], [], [(0, 1, 2, 3)])
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    return ob, [tuple(c) for c in corners]


def make_camera_object(R, C):
    """A Blender camera matching the pose and Kinect intrinsics (for inspection/.blend)."""
    cam = bpy.data.cameras.new("KinectDepth")
    cam.sensor_fit = "HORIZONTAL"
    cam.sensor_width = 36.0
    cam.lens = FOCAL_PX / WIDTH * cam.sensor_width
    ob = bpy.data.objects.new("KinectDepth", cam)
    bpy.context.scene.collection.objects.link(ob)
    # Blender cameras look along -local z with local y up: OpenCV axes x (-y) (-z).
    Rb = R @ np.diag([1.0, -1.0, -1.0])
    ob.matrix_world = Matrix([list(Rb[0]) + [C[0]], list(Rb[1]) + [C[1]],
                              list(Rb[2]) + [C[2]], [0, 0, 0, 1]])
    bpy.context.scene.render.resolution_x = WIDTH
    bpy.context.scene.render.resolution_y = HEIGHT
    return ob


def cast_body(bvh, R, C, us, vs):
    """Planar depth of the body per pixel (inf = miss)."""
    dirs = pixel_rays(R, us.astype(float), vs.astype(float))
    origin = Vector(C)
    cast = bvh.ray_cast
    # ray_cast returns the distance along the (normalised) ray; the rays have camera-z
    # component 1, so planar depth = distance / |direction|.
    dist = [h[3] if h[3] is not None else math.inf for h in (cast(origin, d) for d in dirs.tolist())]
    return np.asarray(dist, float) / np.linalg.norm(dirs, axis=1)


def render_clean_depth(bvh, verts, R, C, background):
    """Clean planar depth image: body by BVH ray casting, where the body can be, else planes.

    Coarse pass every COARSE px over the body's projected bounding box, then every pixel of
    the coarse cells next to a body hit. No body part is thinner than ~10 px at 3 m (hand
    0.056 m x 580 / 3), so a 4 px coarse grid cannot step over one."""
    COARSE = 4
    depth = background.copy()
    pc = (verts - C) @ R
    pc = pc[pc[:, 2] > 0.05]
    if len(pc) == 0:
        return depth
    u = pc[:, 0] / pc[:, 2] * FOCAL_PX + CX
    v = pc[:, 1] / pc[:, 2] * FOCAL_PX + CY
    u0, u1 = max(0, int(u.min()) - 2), min(WIDTH - 1, int(u.max()) + 2)
    v0, v1 = max(0, int(v.min()) - 2), min(HEIGHT - 1, int(v.max()) + 2)
    if u0 > u1 or v0 > v1:
        return depth
    gu, gv = np.meshgrid(np.arange(u0, u1 + 1, COARSE), np.arange(v0, v1 + 1, COARSE))
    coarse = cast_body(bvh, R, C, gu.ravel(), gv.ravel()).reshape(gu.shape)
    hit = np.isfinite(coarse)
    # dilate by one coarse cell
    dil = hit.copy()
    dil[1:, :] |= hit[:-1, :]
    dil[:-1, :] |= hit[1:, :]
    dil[:, 1:] |= dil[:, :-1].copy()
    dil[:, :-1] |= dil[:, 1:].copy()
    fine = np.zeros((HEIGHT, WIDTH), bool)
    for (i, k) in zip(*np.nonzero(dil)):
        vv, uu = gv[i, k], gu[i, k]
        fine[max(0, vv - COARSE):vv + COARSE + 1, max(0, uu - COARSE):uu + COARSE + 1] = True
    vs, us = np.nonzero(fine)
    body = cast_body(bvh, R, C, us, vs)
    depth[vs, us] = np.minimum(depth[vs, us], body)
    return depth


def kinect_noise(clean, rng):
    z = clean.copy()
    valid = np.isfinite(z) & (z > 0)
    fb = FOCAL_PX * BASELINE_M
    disp = np.where(valid, fb / np.where(valid, z, 1.0), 0.0)
    disp = disp + rng.normal(0.0, KINECT_SIGMA_COEFF * fb, disp.shape)
    disp = np.round(disp / DISPARITY_STEP_PX) * DISPARITY_STEP_PX
    with np.errstate(divide="ignore"):
        zn = np.where(valid & (disp > 0), fb / np.where(disp > 0, disp, 1.0), 0.0)
    # discontinuities on the clean depth (inf background counts as far)
    zc = np.where(valid, clean, 1e3)
    edge = np.zeros_like(valid)
    jump_v = np.abs(np.diff(zc, axis=0)) > EDGE_JUMP_M
    jump_h = np.abs(np.diff(zc, axis=1)) > EDGE_JUMP_M
    edge[1:, :] |= jump_v
    edge[:-1, :] |= jump_v
    edge[:, 1:] |= jump_h
    edge[:, :-1] |= jump_h
    band = edge.copy()
    for _ in range(EDGE_BAND_PX):
        b = band.copy()
        b[1:, :] |= band[:-1, :]
        b[:-1, :] |= band[1:, :]
        b[:, 1:] |= band[:, :-1]
        b[:, :-1] |= band[:, 1:]
        band = b
    drop = (band & (rng.random(z.shape) < EDGE_DROP_P)) | (rng.random(z.shape) < RANDOM_DROP_P)
    zn[drop] = 0.0
    zn[(zn < RANGE_MIN_M) | (zn > RANGE_MAX_M)] = 0.0
    return np.round(zn * 1000.0).astype(np.uint16)


# The part groups each joint belongs to (for --occlusion part).
JOINT_FAMILIES = {}
for _n in ("waist", "spine", "chest", "neck", "head", "head_tip", "left_collar", "right_collar"):
    JOINT_FAMILIES[_n] = ("BodyTrunk",)
for _side, _arm, _leg in (("left", "ArmLeft", "LegLeft"), ("right", "ArmRight", "LegRight")):
    JOINT_FAMILIES[f"{_side}_upper_arm"] = ("BodyTrunk", _arm)
    JOINT_FAMILIES[f"{_side}_forearm"] = JOINT_FAMILIES[f"{_side}_hand"] = (_arm,)
    JOINT_FAMILIES[f"{_side}_upper_leg"] = ("BodyTrunk", _leg)
    for _n in ("lower_leg", "foot", "leg_toes"):
        JOINT_FAMILIES[f"{_side}_{_n}"] = (_leg,)


def keypoints(joints, clean, R, C, rng, surface_offsets, occlusion="depth", body=None, bvh=None):
    """OpenPose keypoints; surface_offsets[j] collects (joint z - clean depth at its pixel)
    for visible joints: the surface-to-centre offset the depth shows (a diagnostic).

    occlusion "depth" (the task protocol): occluded when the clean depth at the joint's pixel
    is more than OCCLUSION_MARGIN_M in front of the joint. "part" (a sensitivity variant):
    additionally the surface hit at that pixel must belong to a part group the joint is not
    in (so a trunk joint seen obliquely through its own trunk, more than 0.15 m of it at
    60 deg, is not occluded; a hip behind the thigh in a squat still is)."""
    out, n_occ = [], 0
    for j, p in enumerate(joints):
        if not np.all(np.isfinite(p)):
            out += [0.0, 0.0, 0.0]
            continue
        pc = (p - C) @ R
        if pc[2] <= 0.05:
            out += [0.0, 0.0, 0.0]
            continue
        u = pc[0] / pc[2] * FOCAL_PX + CX
        v = pc[1] / pc[2] * FOCAL_PX + CY
        ui, vi = int(round(u)), int(round(v))
        if not (0 <= ui < WIDTH and 0 <= vi < HEIGHT):
            out += [0.0, 0.0, 0.0]
            continue
        occluded = np.isfinite(clean[vi, ui]) and clean[vi, ui] < pc[2] - OCCLUSION_MARGIN_M
        if occluded and occlusion == "part":
            d = pixel_rays(R, np.array([float(ui)]), np.array([float(vi)]))[0]
            hit = bvh.ray_cast(Vector(C), Vector(d.tolist()))
            if hit[2] is not None and body.family_of_face(hit[2]) in JOINT_FAMILIES[JOINT_NAMES[j]]:
                occluded = False
        if not occluded and np.isfinite(clean[vi, ui]):
            surface_offsets[j].append(pc[2] - clean[vi, ui])
        sigma = FOCAL_PX * KEYPOINT_NOISE_M / pc[2]
        conf = rng.uniform(*CONF_RANGE)
        if occluded:
            n_occ += 1
            sigma *= OCCLUDED_NOISE_FACTOR
            conf *= OCCLUDED_CONF_FACTOR
        un, vn = u + rng.normal(0, sigma), v + rng.normal(0, sigma)
        missed = rng.random() < MISS_P
        if missed or not (0 <= un <= WIDTH - 1 and 0 <= vn <= HEIGHT - 1):
            out += [0.0, 0.0, 0.0]
        else:
            out += [round(float(un), 3), round(float(vn), 3), round(float(conf), 4)]
    return out, n_occ


def write_recording_json(path, R, C, rate, meta):
    doc = {"format": "kinemo-recording", "version": 1, "rate_hz": round(rate, 3), "layout": "uiprmd22",
           "depth_units_m": 0.001,
           "depth_camera": {"width": WIDTH, "height": HEIGHT, "fx": FOCAL_PX, "fy": FOCAL_PX,
                            "cx": CX, "cy": CY, "distortion": [0.0, 0.0, 0.0, 0.0, 0.0]},
           "camera_to_world": {"rotation": [[float(x) for x in row] for row in R],
                               "translation_m": [float(x) for x in C]},
           "metadata": meta}
    with open(path, "w") as f:
        json.dump(doc, f, indent=1)


def parse_list(s):
    return [float(x) for x in str(s).split(",") if x.strip()]


def main(argv):
    ap = argparse.ArgumentParser()
    ap.add_argument("--motion")
    ap.add_argument("--out")
    ap.add_argument("--distance", default="2.5")
    ap.add_argument("--angle", default="0")
    ap.add_argument("--frames", type=int, default=0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--occlusion", choices=["depth", "part"], default="depth",
                    help="depth: the task's rule (default); part: also needs another part in front")
    ap.add_argument("--self-test", action="store_true")
    args = ap.parse_args(argv)
    clear_scene()
    if args.self_test:
        return self_test()
    if not args.motion or not args.out:
        ap.error("--motion and --out are required")
    pos, rate = read_motion_csv(args.motion)
    if args.frames > 0:
        pos = pos[:args.frames]
    dists, angles = parse_list(args.distance), parse_list(args.angle)
    setups = [(d, a) for d in dists for a in angles]
    multi = len(setups) > 1
    hip_centre, front, left, floor_y = scene_setup(pos)
    up = np.array([0.0, 1.0, 0.0])
    wall_p = hip_centre - WALL_BEHIND_M * front
    floor_p = np.array([hip_centre[0], floor_y, hip_centre[2]])
    planes = [(front, wall_p), (up, floor_p)]
    make_plane_object("Wall", wall_p, front, 6.0)
    make_plane_object("Floor", floor_p, up, 8.0)
    vv, uu = np.mgrid[0:HEIGHT, 0:WIDTH]
    cams = []
    for d, a in setups:
        R, C = camera_pose(hip_centre, front, left, floor_y, d, a)
        out = os.path.join(args.out, f"d{d:g}_a{a:g}") if multi else args.out
        os.makedirs(os.path.join(out, "depth"), exist_ok=True)
        os.makedirs(os.path.join(out, "keypoints"), exist_ok=True)
        bg = plane_depth(R, C, uu.astype(float), vv.astype(float), planes)
        rng = np.random.default_rng([args.seed, int(round(d * 1000)), int(round(a * 10)) + 5000])
        write_recording_json(os.path.join(out, "recording.json"), R, C, rate,
                             {"renderer": "blender-metaballs (scripts/blender/render_recording.py)",
                              "motion": os.path.basename(args.motion),
                              "distance_m": f"{d:g}", "angle_deg": f"{a:g}",
                              "seed": str(args.seed), "occlusion": args.occlusion,
                              "blender": bpy.app.version_string})
        cams.append({"R": R, "C": C, "out": out, "bg": bg, "rng": rng, "occ": 0, "n": 0})
    make_camera_object(cams[0]["R"], cams[0]["C"])
    body = MetaBody()
    t_mesh = t_cast = t_noise = 0.0
    surf_dist = {j: [] for j in range(len(JOINT_NAMES))}
    t_start = time.time()
    for t in range(len(pos)):
        t0 = time.time()
        body.build(pos[t])
        verts, tris = body.mesh()
        bvh = BVHTree.FromPolygons(verts.tolist(), tris.tolist())
        t1 = time.time()
        t_mesh += t1 - t0
        for cam in cams:
            t1 = time.time()
            clean = render_clean_depth(bvh, verts, cam["R"], cam["C"], cam["bg"])
            t2 = time.time()
            t_cast += t2 - t1
            png = kinect_noise(clean, cam["rng"])
            write_png16(os.path.join(cam["out"], "depth", f"{t:06d}.png"), png)
            kp, n_occ = keypoints(pos[t], clean, cam["R"], cam["C"], cam["rng"], surf_dist,
                                  args.occlusion, body, bvh)
            cam["occ"] += n_occ
            cam["n"] += len(JOINT_NAMES)
            with open(os.path.join(cam["out"], "keypoints", f"{t:06d}_keypoints.json"), "w") as f:
                json.dump({"version": 1.3, "people": [{"person_id": [-1],
                                                       "pose_keypoints_2d": kp}]}, f)
            t_noise += time.time() - t2
    total = time.time() - t_start
    nf = max(1, len(pos))
    print(f"RENDER frames={len(pos)} setups={len(setups)} total_s={total:.1f} "
          f"mesh_s_per_frame={t_mesh / nf:.3f} cast_s_per_view={t_cast / nf / len(cams):.3f} "
          f"noise_io_s_per_view={t_noise / nf / len(cams):.3f} "
          f"s_per_view_frame={total / nf / len(cams):.3f}")
    for cam in cams:
        print(f"SETUP {cam['out']} occluded_keypoints={cam['occ']}/{cam['n']}")
    print("SURFACE_OFFSET_MM (joint depth - surface depth at its pixel, visible joints, all set-ups) " + " ".join(
        f"{JOINT_NAMES[j]}={1000 * np.mean(v):.0f}" for j, v in surf_dist.items() if v))
    return 0


def self_test():
    """Planar depth, analytic planes vs Blender objects, PNG round trip."""
    ok = True
    rng = np.random.default_rng(0)
    # 1. camera at origin looking along world -Z... use a generic pose: plane at known z.
    R, C = camera_pose(np.array([0.0, 0.9, 0.0]), np.array([0.0, 0.0, 1.0]),
                       np.array([1.0, 0.0, 0.0]), 0.0, 2.5, 30.0)
    zc = R[:, 2]
    plane_c = C + 2.0 * zc
    ob, _ = make_plane_object("TestPlane", plane_c, zc, 10.0)
    me = ob.data
    bvh = BVHTree.FromPolygons([tuple(v.co) for v in me.vertices], [tuple(p.vertices) for p in me.polygons])
    us = rng.uniform(0, WIDTH - 1, 200)
    vs = rng.uniform(0, HEIGHT - 1, 200)
    z = cast_body(bvh, R, C, us, vs)
    err = np.max(np.abs(z - 2.0))
    print(f"SELFTEST planar depth of a fronto-parallel plane at 2.0 m: max |err| = {err:.2e} m "
          f"(ray length at the corner would be {2.0 * math.hypot(CX / FOCAL_PX, CY / FOCAL_PX, 1):.3f} m)")
    ok &= err < 1e-5
    # 2. analytic wall/floor vs BVH of the Blender plane objects
    front, up = np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])
    wall_p, floor_p = np.array([0.0, 0.9, -1.0]), np.array([0.0, 0.0, 0.0])
    _, wc = make_plane_object("Wall", wall_p, front, 6.0)
    _, fc = make_plane_object("Floor", floor_p, up, 8.0)
    bvh2 = BVHTree.FromPolygons(wc + fc, [(0, 1, 2, 3), (4, 5, 6, 7)])
    a = plane_depth(R, C, us, vs, [(front, wall_p), (up, floor_p)])
    b = cast_body(bvh2, R, C, us, vs)
    both = np.isfinite(a) & np.isfinite(b)
    err2 = np.max(np.abs(a[both] - b[both])) if both.any() else 0.0
    print(f"SELFTEST analytic wall/floor vs Blender objects: {both.sum()}/200 hits agree, "
          f"max |err| = {err2:.2e} m, disagreeing hit/miss = {(np.isfinite(a) != np.isfinite(b)).sum()}")
    ok &= err2 < 1e-5 and (np.isfinite(a) == np.isfinite(b)).all()
    # 3. PNG round trip
    img = rng.integers(0, 65536, (HEIGHT, WIDTH)).astype(np.uint16)
    img[0, 0], img[0, 1] = 0, 65535
    path = "/tmp/_render_recording_selftest.png"
    write_png16(path, img)
    same = np.array_equal(read_png16(path), img)
    print(f"SELFTEST 16-bit PNG round trip exact: {same}")
    ok &= same
    # 4. noise: sigma_z at 2.5 m (disparity-domain noise + quantisation)
    z0 = np.full((200, 200), 2.5)
    zn = kinect_noise(z0, rng).astype(float) / 1000.0
    zn = zn[zn > 0]
    print(f"SELFTEST noise at 2.5 m: std {1000 * zn.std():.1f} mm (model sigma "
          f"{1000 * KINECT_SIGMA_COEFF * 6.25:.1f} mm before 1/8 px quantisation, step "
          f"{1000 * 6.25 / (FOCAL_PX * BASELINE_M) * DISPARITY_STEP_PX:.1f} mm)")
    print("SELFTEST", "PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    rc = main(argv)
    if rc:
        sys.exit(rc)
