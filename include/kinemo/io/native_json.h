// Native JSON, the exchange format of the server and the other tools (docs/FORMATS.md):
//
//   {"format": "kinemo-motion", "version": 1,
//    "layout": {"id": "kinect_v2", "joints": ["SpineBase", ...], "parents": [-1, 0, ...]},
//    "rate_hz": 30.0,
//    "metadata": {"subject": "", "action": "", "repetition": "", "label": "",
//                 "source_file": "", "source_format": "", "extra": {"k": "v"}},
//    "frame_labels": ["up", "down", ...],            (optional, one per frame)
//    "frames": [{"t": 0.0, "joints": [[x, y, z, c], [null, null, null, 0], ...]}, ...]}
//
// Metres, +Y up (docs/CONVENTIONS.md); a missing joint is [null, null, null, 0]. The layout
// is embedded, so any layout (registered or custom) travels with the data; a registered
// id whose joints and parents match the registry is resolved to the registered layout.
#pragma once

#include <string>
#include <string_view>

#include "kinemo/core/motion.h"
#include "kinemo/io/motion_io.h"

namespace kinemo::io {

inline constexpr const char* kNativeJsonFormatName = "kinemo-motion";
inline constexpr int kNativeJsonVersion = 1;

// Throws ParseError naming the JSON path that is wrong (e.g. "frames[3].joints[2]").
Motion ParseNativeJson(std::string_view text, const std::string& source_name,
                       const ReadOptions& options = {});
std::string FormatNativeJson(const Motion& motion, const WriteOptions& options = {});

}  // namespace kinemo::io
