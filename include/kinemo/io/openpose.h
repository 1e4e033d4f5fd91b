// OpenPose keypoint JSON (docs/FORMATS.md, "OpenPose"): one file per video frame,
// {"version": 1.3, "people": [{"pose_keypoints_2d": [x0, y0, c0, x1, y1, c1, ...]}, ...]},
// read from a directory of such files (sorted by name, natural order) or one file.
//  - Layout by keypoint count: 18 -> coco18, 17 -> coco17, 25 -> openpose_body25 or
//    openpose_body25b. The two 25-point models are told apart from the data: in BODY_25,
//    keypoint 8 (MidHip) lies at the midpoint of 9 and 12 (the hips); in BODY_25B those
//    are the right elbow, left wrist and right hip. ReadOptions::layout overrides.
//  - Pixel coordinates (u right, v down) stored as (u, v, 0), metadata extra dimensions=2,
//    coordinates=image_pixels; c is the confidence and c = 0 is a missing keypoint.
//  - One person per motion, chosen by ReadOptions::person: largest bounding box,
//    highest mean confidence, or tracked (the first frame's largest person, then in each
//    frame the person nearest the previous choice; see ChoosePerson).
//  - No rate in the files: 30 Hz assumed (metadata extra rate_assumed=true) unless
//    ReadOptions::rate_hz is given.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "kinemo/core/motion.h"
#include "kinemo/io/motion_io.h"

namespace kinemo::io {

// One detected person: 3 x K (u, v, confidence) per keypoint.
struct OpenPosePerson {
  Eigen::Matrix3Xd keypoints;
};

struct OpenPoseFrameText {
  std::string name;  // for messages, e.g. the file path
  std::string text;
};

// Parses one frame's JSON. Throws ParseError.
std::vector<OpenPosePerson> ParseOpenPoseFrame(std::string_view text, const std::string& source_name);

// The layout for `keypoint_count` keypoints given every person seen (see above). Throws
// InvalidArgument when no built-in layout has that many keypoints.
LayoutPtr GuessOpenPoseLayout(int keypoint_count, const std::vector<const OpenPosePerson*>& people);

// Index of the chosen person in `people`, or -1 when empty. `previous` is the last chosen
// person's keypoints (empty for the first frame); used by kTracked.
int ChoosePerson(const std::vector<OpenPosePerson>& people, PersonSelection selection,
                 const Eigen::Matrix3Xd& previous);

// Frames already in memory (the fuzz entry point); `source_name` names the sequence.
Motion ParseOpenPoseFrames(const std::vector<OpenPoseFrameText>& frames,
                           const std::string& source_name, const ReadOptions& options = {});

// A directory of *.json frames, or a single frame file.
Motion ReadOpenPose(const std::filesystem::path& path, const ReadOptions& options = {});

// True when `head` (the start of a JSON file) looks like an OpenPose frame.
bool LooksLikeOpenPoseJson(std::string_view head);

}  // namespace kinemo::io
