// MediaPipe Pose landmark CSV (as written by the exercise-correction-mediapipe project and
// similar tools; docs/FORMATS.md, "MediaPipe landmark CSV"): a header with an optional
// `label` column and `<landmark>_x,<landmark>_y,<landmark>_z,<landmark>_v` for any subset of
// MediaPipe's 33 landmark names; one row per video frame.
//  - Layout mediapipe33; landmarks absent from the header are missing in every frame.
//  - x, y are image-normalised (x right, y down), z is MediaPipe's relative depth on the
//    scale of x; stored as is with metadata extra dimensions=3, coordinates=image_normalised.
//  - v (visibility, [0, 1]) is the confidence; v = 0 makes the landmark missing.
//  - The label column becomes metadata.frame_labels (one per frame; e.g. C/L/H error codes,
//    or up/down phases in squat_test.csv). The file states no rate: 30 Hz is assumed and
//    marked (metadata extra rate_assumed=true); pass ReadOptions::rate_hz to override.
#pragma once

#include <string>
#include <string_view>

#include "kinemo/core/motion.h"
#include "kinemo/io/motion_io.h"

namespace kinemo::io {

Motion ParseMediaPipeCsv(std::string_view text, const std::string& source_name,
                         const ReadOptions& options = {});

// True when a CSV header line looks like MediaPipe landmarks (e.g. "label,nose_x,...").
bool LooksLikeMediaPipeCsvHeader(std::string_view header_line);

}  // namespace kinemo::io
