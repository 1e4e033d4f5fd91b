// BVH (Biovision Hierarchy) motion files: read, write, forward kinematics, and conversion
// to and from Motion (docs/FORMATS.md, "BVH").
//
// A BvhDocument is the file as written: the joint tree in file (depth-first) order with
// offsets in file units, each joint's channels in file order, the frame time, and one row
// of channel values per frame (positions in file units, rotations in degrees). It is the
// type to use to write a fitted skeleton (fit module): fill joints, frame_time_s and
// values, then WriteBvh. Writing then reading gives the same document back (numbers to
// the written precision; 9 significant digits by default).
//
// Transform convention (the de-facto standard, as implemented by Blender and the CMU
// converters): a joint's local transform is T(offset) followed by its channels applied in
// file order, each channel a translation along or a rotation about the joint's *current*
// (intrinsic) axis; "Zrotation Yrotation Xrotation" means R = Rz * Ry * Rx acting on column
// vectors. World transform = parent's world * local. Angles in the file are degrees.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "kinemo/core/motion.h"
#include "kinemo/io/motion_io.h"

namespace kinemo::io {

enum class BvhChannel { kXposition, kYposition, kZposition, kXrotation, kYrotation, kZrotation };
std::string_view ToString(BvhChannel channel);  // "Xposition", ...

struct BvhJoint {
  std::string name;                       // "End Site" nodes are named "<parent>_end"
  int parent = -1;                        // index into BvhDocument::joints, -1 for the root
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // from the parent, file units
  std::vector<BvhChannel> channels;       // empty for end sites
  bool is_end_site = false;
};

struct BvhDocument {
  std::vector<BvhJoint> joints;  // depth-first file order; parents precede children
  double frame_time_s = 1.0 / 30.0;
  // num_frames x num_channels(): every joint's channels, in joint order then channel order.
  Eigen::MatrixXd values;

  int num_frames() const { return static_cast<int>(values.rows()); }
  int num_channels() const;
  // Column of `joint`'s first channel in `values`.
  int channel_offset(int joint) const;
  // Throws InvalidArgument when the document is not a valid BVH tree (one root first,
  // parents before children, end sites without channels or children, values' width).
  void Validate() const;
};

// Parses BVH text. Throws ParseError naming the line and what was expected.
BvhDocument ParseBvh(std::string_view text, const std::string& source_name);
// Formats a document; `precision` significant digits for offsets and channel values.
std::string FormatBvh(const BvhDocument& document, int precision = 9);
BvhDocument ReadBvh(const std::filesystem::path& path);
void WriteBvh(const BvhDocument& document, const std::filesystem::path& path, int precision = 9);

// World positions of every joint (end sites included) in `frame`, file units, 3 x joints.
Eigen::Matrix3Xd ForwardKinematics(const BvhDocument& document, int frame);
// The same with world rotations of every joint (3x3 each, joint order).
void ForwardKinematics(const BvhDocument& document, int frame, Eigen::Matrix3Xd* positions,
                       std::vector<Eigen::Matrix3d>* world_rotations);

// BVH has no unit. The scale to metres guessed from the rest pose's largest extent E (all
// channels zero; a human standing or in T-pose spans about 1.5-2 m in height or arm span):
//   E in [0.5, 3)      -> metres        (1)
//   E in [12, 45)      -> CMU units     (0.05644 = 2.54 cm / 0.45, the ASF "length 0.45"
//                                        inch scale used by the CMU BVH conversions)
//   E in [45, 130)     -> inches        (0.0254)
//   E in [130, 300)    -> centimetres   (0.01)
//   E in [500, 3000)   -> millimetres   (0.001)
// Anything else throws InvalidArgument asking for an explicit scale
// (ReadOptions::unit_scale_to_m, `--unit-scale`). `unit_name` (optional) receives the name.
double GuessBvhScaleToMetres(const BvhDocument& document, std::string* unit_name = nullptr);

// The motion of every joint (end sites with a non-zero offset included, zero-length end
// sites dropped), in metres. The layout: a registered one when the BVH's joint names and
// tree are exactly a registered layout's (joints reordered to it), otherwise a custom
// layout "bvh:<source stem>" whose core mapping comes from GuessCoreMapping and whose rest
// offsets are the BVH offsets in metres. Rate = 1 / frame time.
Motion BvhToMotion(const BvhDocument& document, const std::string& source_name,
                   const ReadOptions& options = {});

// A BVH that reproduces `motion`'s joint positions: offsets = each bone's mean length
// along its direction in the first frame where both ends are visible (metres); root with 6
// channels (Xposition Yposition Zposition Zrotation Yrotation Xrotation), the others with
// 3 (Zrotation Yrotation Xrotation). Each joint's world rotation is the minimal rotation
// taking its child's rest offset onto the observed bone (one child), or the best-fit
// rotation of all children's offsets (Kabsch; several children). Positions are reproduced
// exactly when bone lengths are constant; joints missing in a frame keep the previous
// frame's rotation (BVH cannot say "missing"). Throws InvalidArgument for an empty motion.
BvhDocument BvhFromMotion(const Motion& motion);

}  // namespace kinemo::io
