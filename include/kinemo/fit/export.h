// Exporting a fitted skeleton: BVH (Blender, MotionBuilder), joint-angle tables (OpenSim
// MOT/STO via kinemo/io/angle_table.h), and a JSON-ready per-frame summary.
#pragma once

#include "kinemo/fit/fitter.h"
#include "kinemo/io/angle_table.h"
#include "kinemo/io/bvh.h"

namespace kinemo::fit {

// A BVH of the fitted model: the model's bone offsets (metres, its own fixed lengths) and
// per joint the local rotation of the fit as Zrotation Yrotation Xrotation; the root
// also carries Xposition Yposition Zposition. Leaves (no rotation in the model) keep
// their names as JOINTs with three zero rotation channels and a zero-length End Site
// (which BVH readers, ours included, drop). Frames that could not be fitted repeat the
// previous pose (BVH cannot say "missing"). Units: metres.
io::BvhDocument FittedSkeletonBvh(const FitResult& result);

// The joint angles of every frame in degrees (AngleColumnNames / AngleRow); rows of frames
// that could not be fitted are NaN.
io::AngleTable FittedAngleTable(const FitResult& result);

// R = Rz(z) Ry(y) Rx(x) (BVH "Zrotation Yrotation Xrotation"): returns (z, y, x), radians.
Eigen::Vector3d EulerZyx(const Eigen::Matrix3d& rotation);

}  // namespace kinemo::fit
