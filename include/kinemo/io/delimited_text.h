// Generic delimited text (docs/FORMATS.md, "Generic delimited text"): numbers only, the
// layout given by the caller (ReadOptions::layout), in one of two orientations:
//  - "frame": one frame per line, num_joints x (3 or 4) values, optionally preceded by a
//    time column in seconds (detected from the count: 3n+1 or 4n+1 values);
//  - "joint": one joint per line (3 or 4 values), frames separated by blank lines, or
//    consecutive groups of num_joints lines when there are no blank lines.
// Delimiter: tab, ';', ',' or runs of spaces, guessed from the first data line. LF, CRLF
// and CR line ends. A first line that is not numeric is a header and skipped; lines
// starting with '#' are comments. Values are scaled by ReadOptions::unit_scale_to_m
// (0 = metres). The 4th value is a confidence in [0, 1]; non-finite coordinates or
// confidence 0 make the joint missing.
#pragma once

#include <string>
#include <string_view>

#include "kinemo/core/motion.h"
#include "kinemo/io/motion_io.h"

namespace kinemo::io {

// Throws InvalidArgument when options.layout is null or the orientation unknown, and
// ParseError naming the line for anything in the text.
Motion ParseDelimitedText(std::string_view text, const std::string& source_name,
                          const ReadOptions& options);

// One frame per line, x y z c per joint, tab separated, with a leading time column.
std::string FormatDelimitedText(const Motion& motion, const WriteOptions& options = {});

}  // namespace kinemo::io
