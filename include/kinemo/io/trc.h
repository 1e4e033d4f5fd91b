// TRC, OpenSim's marker trajectory format (read + write; docs/FORMATS.md, "TRC"):
//   PathFileType 4 (X/Y/Z) <name>
//   DataRate CameraRate NumFrames NumMarkers Units OrigDataRate OrigDataStartFrame OrigNumFrames
//   <values>
//   Frame# Time <marker> \t\t <marker> ...
//   \t\t X1 Y1 Z1 X2 ...
//   <frame> <time> x y z ...      (tab separated; empty fields = marker missing)
// Units m or mm (or cm) -> metres. OpenSim is +Y up, right-handed, as we are: no axis
// change. The layout: a registered layout when the marker names are exactly its joints,
// otherwise a custom marker layout "trc:<file stem>" (every marker a child of the first),
// whose core mapping is guessed from the names (so Pose2Sim's RHip/LHip/Neck... work).
#pragma once

#include <string>
#include <string_view>

#include "kinemo/core/motion.h"
#include "kinemo/io/motion_io.h"

namespace kinemo::io {

Motion ParseTrc(std::string_view text, const std::string& source_name, const ReadOptions& options = {});
// Written in metres; `file_name` goes into the first header line.
std::string FormatTrc(const Motion& motion, const std::string& file_name,
                      const WriteOptions& options = {});

}  // namespace kinemo::io
