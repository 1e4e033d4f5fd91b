// Native CSV: `frame,time_s,<joint>_x,<joint>_y,<joint>_z[,<joint>_c]`, metres, one row per
// frame. The joint names of a registered layout let the layout be recognised from the
// header. A missing joint has empty (or `nan`) x/y/z and c = 0. See docs/FORMATS.md.
#pragma once

#include <string>
#include <string_view>

#include "kinemo/core/motion.h"
#include "kinemo/io/motion_io.h"

namespace kinemo::io {

Motion ParseNativeCsv(std::string_view text, const std::string& source_name,
                      const ReadOptions& options = {});
std::string FormatNativeCsv(const Motion& motion, const WriteOptions& options = {});

}  // namespace kinemo::io
