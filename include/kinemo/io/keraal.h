// KERAAL low-back-pain rehabilitation dataset (Blanchard et al. / Nguyen et al., KERAAL
// repository doc/readme_files_format.txt), three file kinds (docs/FORMATS.md, "KERAAL"):
//  - Kinect text: one frame per line, 175 space-separated values = 25 joints x
//    (x y z qx qy qz qw), metres, Kinect v2 camera space (right-handed, +Y up, so no axis
//    change), CRLF or LF. The joint order is the Kinect SDK JointType order, i.e. our
//    kinect_v2 layout (checked on the data: bone-length CV 1.5-4% on the legs and trunk).
//    A joint at exactly (0, 0, 0) is missing (the SDK never reports a tracked joint at the
//    sensor origin). Orientations are not kept. 30 Hz (Kinect v2).
//  - Vicon text: 119 values = 17 rigid targets x (x y z qx qy qz qw), keraal_vicon17
//    layout, millimetres, Z up -> metres, +Y up via (x, y, z) -> (x, z, -y). Rate not
//    stated: 60 Hz inferred (each Vicon file holds 1.98-2.02x the frames of the 30 Hz
//    Kinect file of the same session).
//  - Keypoint JSON {"positions": {"<frame>": {"<joint>": [x, y(, z)]}}} from OpenPose
//    (COCO-18 names, coco18), BlazePose (MediaPipe's 33 names, mediapipe33) and AlphaPose
//    (keys "0".."16", coco17). Image-normalised coordinates: stored as (x, y, 0) with
//    metadata extra dimensions=2 (or (x, y, z) with dimensions=3 for BlazePose), coordinates
//    = image_normalised (docs/CONVENTIONS.md). Joints absent from a frame are missing.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>

#include "kinemo/core/motion.h"
#include "kinemo/io/motion_io.h"

namespace kinemo::io {

inline constexpr double kKeraalKinectRateHz = 30.0;
inline constexpr double kKeraalViconInferredRateHz = 60.0;
inline constexpr int kKeraalValuesPerTarget = 7;  // x y z qx qy qz qw

Motion ParseKeraalKinect(std::string_view text, const std::string& source_name,
                         const ReadOptions& options = {});
Motion ParseKeraalVicon(std::string_view text, const std::string& source_name,
                        const ReadOptions& options = {});
Motion ParseKeraalKeypointJson(std::string_view text, const std::string& source_name,
                               const ReadOptions& options = {});

// Subject, exercise, label and recording id from a KERAAL file name
// (G3-<Modality>-<Exercise>-<Participant><Trial>-<...>-<Label>-<Recording>.<ext>).
void FillKeraalMetadataFromName(const std::filesystem::path& path, MotionMetadata* metadata);

// Content sniffing for the registry: number of whitespace-separated values on the first
// line of `head` (175 -> Kinect, 119 -> Vicon).
int CountValuesOnFirstLine(std::string_view head);

}  // namespace kinemo::io
