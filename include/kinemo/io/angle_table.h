// A table of joint angles over time, and OpenSim's MOT/STO text formats for it
// (docs/FORMATS.md, "MOT / STO"). Library code keeps angles in radians; this table is an
// edge type and holds DEGREES, as the files (inDegrees=yes) and their readers expect.
//
//   <name>                 (first line: the table's name)
//   version=1              (STO only)
//   nRows=<frames>
//   nColumns=<1 + angles>
//   inDegrees=yes
//   endheader
//   time   <angle 1>  <angle 2> ...     (tab separated)
//   0.000  12.5       ...               (missing value: NaN)
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

namespace kinemo::io {

struct AngleTable {
  std::string name = "kinemo";     // first header line
  std::vector<std::string> names;  // column names, e.g. "knee_angle_r"
  std::vector<double> times_s;     // one per row, non-decreasing
  Eigen::MatrixXd values_deg;      // rows = times, columns = names; NaN = missing

  int num_rows() const { return static_cast<int>(times_s.size()); }
  int num_columns() const { return static_cast<int>(names.size()); }
  // Throws InvalidArgument when sizes disagree, a name is empty/has a tab or is repeated,
  // or times are not finite and non-decreasing.
  void Validate() const;
};

enum class AngleFileFlavour { kMot, kSto };

std::string FormatAngleTable(const AngleTable& table, AngleFileFlavour flavour, int precision = 8);
void WriteMot(const AngleTable& table, const std::filesystem::path& path);
void WriteSto(const AngleTable& table, const std::filesystem::path& path);

// Reads MOT or STO (either header). A table with inDegrees=no is converted to degrees.
// Throws ParseError naming the line.
AngleTable ParseAngleTable(std::string_view text, const std::string& source_name);
AngleTable ReadAngleTable(const std::filesystem::path& path);

}  // namespace kinemo::io
