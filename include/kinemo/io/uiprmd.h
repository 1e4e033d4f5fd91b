// UI-PRMD Kinect recordings (Vakanski et al., Data 2018): *_positions[_inc].txt(.gz) with a
// sibling *_angles[_inc].txt(.gz). Positions are parent-relative offsets except the waist;
// world positions are reconstructed by forward kinematics with the Euler angles. The
// convention (established on the data, see docs/FORMATS.md): angle columns (x, y, z) in
// degrees, local rotation Rz*Rx*Ry, R_world(j) = R_world(parent) * R_local(j),
// p_j = p_parent + R_world(parent) * offset_j; units centimetres.
#pragma once

#include <filesystem>
#include <string_view>

#include "kinemo/core/motion.h"
#include "kinemo/io/motion_io.h"

namespace kinemo::io {

// UI-PRMD Kinect's nominal rate (dataset paper: Kinect v2 at 30 frames/s).
inline constexpr double kUiPrmdKinectRateHz = 30.0;

// Reads a positions file and its angles file (found by name beside it, in ../Angles/).
Motion ReadUiPrmdKinect(const std::filesystem::path& positions_path, const ReadOptions& options = {});

// Reconstruction from already-loaded text (positions and angles CSV, 66 values per line).
Motion ReconstructUiPrmd(std::string_view positions_text, std::string_view angles_text,
                         const std::string& source_name);

// True when `path` is named like a UI-PRMD Kinect positions file.
bool LooksLikeUiPrmdPositions(const std::filesystem::path& path);

}  // namespace kinemo::io
