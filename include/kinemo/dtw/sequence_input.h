// Getting sequences for DTW out of motions and numeric files, with an explicit policy for
// missing values (DTW itself rejects NaN: a NaN cost would silently poison every path).
#pragma once

#include <filesystem>
#include <string_view>

#include <Eigen/Core>

#include "kinemo/core/motion.h"

namespace kinemo::dtw {

// What to do with missing values (a NaN entry; a missing joint of a Motion).
enum class MissingValuePolicy {
  kReject,       // throw InvalidArgument naming the first missing frame and column/joint
  kInterpolate,  // per column, linear interpolation in time between the nearest valid
                 // frames; before the first / after the last valid frame the nearest
                 // valid value is held. A column with no valid value at all is rejected.
  kDropFrames,   // remove every frame with a missing value; all frames missing is rejected
};
std::string_view ToString(MissingValuePolicy policy);  // "reject", "interpolate", "drop"
MissingValuePolicy MissingValuePolicyFromString(std::string_view name);  // InvalidArgument

struct MissingValueSummary {
  int missing_values = 0;  // NaN entries found
  int filled_values = 0;   // filled by interpolation / hold
  int dropped_frames = 0;
};

// Applies the policy in place: NaN means missing; +-inf is always rejected (it is not
// "missing", it is garbage). `name` is used in messages.
MissingValueSummary ApplyMissingValuePolicy(Eigen::MatrixXd* sequence, MissingValuePolicy policy,
                                            std::string_view name = "sequence");

// A motion as a frames x (3 * joints) matrix, columns x, y, z of joint 0, then joint 1, ...
// (metres, the motion's layout order); missing joints handled by `policy`.
Eigen::MatrixXd MotionToSequence(const Motion& motion, MissingValuePolicy policy,
                                 MissingValueSummary* summary = nullptr);

// A plain numeric CSV: one frame per line, one column per dimension, separated by commas
// (or semicolons / tabs / spaces); an optional first line of column names; empty cells and
// "nan"/"NaN" are missing (NaN); '#' starts a comment line. Throws ParseError (file, line,
// what was expected) on a non-numeric cell or a row with a different number of columns,
// IoError when the file cannot be read.
Eigen::MatrixXd ReadNumericCsv(const std::filesystem::path& path);

}  // namespace kinemo::dtw
