// C3D biomechanics files (read; docs/FORMATS.md, "C3D"): the 512-byte header, the
// parameter section (groups and parameters, every data type), and the 3D point data with
// residuals, in integer (scale > 0) or float (scale < 0) storage. Processor types: Intel
// (84, little-endian IEEE) and MIPS (86, big-endian IEEE); DEC (85, VAX floats) is
// rejected with a clear error. Every read is bounds-checked: a file that ends early
// (Optotrak.c3d of the sample data holds 29 of the 1149 frames its header announces) is a
// ParseError naming both counts, or, with ReadOptions::allow_truncated, a partial read
// whose metadata extra "truncated" says so.
//
// To a Motion: POINT:LABELS (and LABELS2...) are the joint names of a custom layout
// "c3d:<file stem>" (markers are not a tree: every marker is a child of the first);
// POINT:UNITS (mm by default) -> metres; the vertical axis (+Z, the lab convention, or
// ReadOptions::vertical_axis) is rotated to +Y, e.g. Z-up (x, y, z) -> (x, z, -y),
// right-handed kept. POINT:Y_SCREEN is only recorded (metadata extra c3d_y_screen): it is
// a display hint, and Qualisys.c3d's "-Z" contradicts its Z-up data. A point
// with a negative residual word (the C3D "invalid" mark) or at exactly (0, 0, 0) is missing.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "kinemo/core/motion.h"
#include "kinemo/io/motion_io.h"

namespace kinemo::io {

struct C3dParameter {
  int data_type = 0;               // -1 char, 1 byte, 2 int16, 4 float
  std::vector<int> dimensions;     // as stored (first dimension varies fastest)
  std::vector<double> numbers;     // data types 1, 2, 4
  std::vector<std::string> strings;  // data type -1: one string per column, trailing blanks trimmed
};

struct C3dDocument {
  int processor_type = 84;  // 84 Intel, 85 DEC, 86 MIPS
  int num_points = 0;
  int first_frame = 1;      // 1-based, as in the header
  int header_frames = 0;    // frames the header announces
  double point_scale = 1.0;  // < 0: float storage
  double frame_rate_hz = 0.0;
  int analog_per_frame = 0;  // analog samples stored after the points of each frame
  std::map<std::string, C3dParameter> parameters;  // "GROUP:NAME", upper case
  std::vector<std::string> labels;                 // one per point
  // Per frame read: 3 x num_points positions in file units (missing = NaN), residuals in
  // file units (-1 for invalid points).
  std::vector<Eigen::Matrix3Xd> points;
  std::vector<Eigen::VectorXd> residuals;
  bool truncated = false;
};

// Parses a whole C3D file from memory. Throws ParseError with a byte offset.
C3dDocument ParseC3d(std::string_view bytes, const std::string& source_name,
                     const ReadOptions& options = {});
Motion C3dToMotion(const C3dDocument& document, const std::string& source_name,
                   const ReadOptions& options = {});

}  // namespace kinemo::io
