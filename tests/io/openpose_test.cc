// OpenPose folders with several people (pose2sim demo, camera 1: a bystander in every
// frame and, in frame 37, the subject split into two detections): person selection.
#include <fmt/format.h>

#include "kinemo/io/motion_io.h"
#include "kinemo/io/openpose.h"
#include "test_util.h"

namespace kinemo::io {
namespace {

using testing::DataPath;

// Mean u of the visible keypoints: the subject stands at u ~ 490 px, the bystander at ~ 62.
double MeanU(const Motion& m, int frame) {
  double sum = 0;
  int n = 0;
  for (int j = 0; j < m.num_joints(); ++j)
    if (!m.is_missing(frame, j)) sum += m.position(frame, j).x(), ++n;
  return n ? sum / n : -1.0;
}

TEST(OpenPose, TrackedAndLargestKeepTheSubjectNotTheBystander) {
  for (auto selection : {PersonSelection::kTracked, PersonSelection::kLargest}) {
    ReadOptions options;
    options.person = selection;
    const Motion m = ReadMotion(DataPath("openpose/cam1_json"), options);
    EXPECT_EQ(m.layout().id(), "openpose_body25b");
    ASSERT_EQ(m.num_frames(), 10);
    EXPECT_EQ(m.metadata.extra.at("max_people_per_frame"), "3");
    for (int f = 0; f < m.num_frames(); ++f)
      EXPECT_GT(MeanU(m, f), 300.0) << ToString(selection) << " frame " << f;
  }
}

TEST(OpenPose, MostConfidentIsFooledBySplitDetections) {
  // In frame 37 the subject's fragments have mean confidences 0.30 and 0.37 over the 25
  // keypoints, the bystander 0.39: "most_confident" picks the bystander there and only
  // there. Documented in docs/FORMATS.md; "tracked" (the default) does not.
  ReadOptions options;
  options.person = PersonSelection::kMostConfident;
  const Motion m = ReadMotion(DataPath("openpose/cam1_json"), options);
  for (int f = 0; f < m.num_frames(); ++f) {
    if (f == 4) {
      EXPECT_LT(MeanU(m, f), 100.0);
    } else {
      EXPECT_GT(MeanU(m, f), 300.0) << f;
    }
  }
}

TEST(OpenPose, TrackedFollowsTheSubjectThroughASplitDetection) {
  // Frame index 4 (cam01.0037.json) holds the subject as two fragments: an upper body at
  // u ~ 656 (area 1.2e5 px^2) and a lower body at u ~ 366 (2.3e5 px^2). "Largest" takes the
  // larger fragment; "tracked" takes the fragment nearest the previous frame's keypoints.
  const auto frames_dir = DataPath("openpose/cam1_json");
  std::vector<OpenPoseFrameText> frames;
  for (int k = 33; k <= 42; ++k) {
    const auto path = frames_dir / fmt::format("cam01.{:04d}.json", k);
    frames.push_back({path.string(), ReadFileBytes(path)});
  }
  const auto split = ParseOpenPoseFrame(frames[4].text, frames[4].name);
  ASSERT_EQ(split.size(), 3u);
  const auto before = ParseOpenPoseFrame(frames[3].text, frames[3].name);
  const Eigen::Matrix3Xd previous = before[ChoosePerson(before, PersonSelection::kLargest, {})].keypoints;
  const int tracked = ChoosePerson(split, PersonSelection::kTracked, previous);
  const int largest = ChoosePerson(split, PersonSelection::kLargest, {});
  EXPECT_EQ(largest, 1);
  // The tracked choice is the one with the smallest mean keypoint displacement.
  auto displacement = [&](int i) {
    double sum = 0;
    int n = 0;
    for (int j = 0; j < previous.cols(); ++j)
      if (previous(2, j) > 0 && split[i].keypoints(2, j) > 0)
        sum += (previous.col(j).head<2>() - split[i].keypoints.col(j).head<2>()).norm(), ++n;
    return n ? sum / n : 1e300;
  };
  for (int i = 0; i < 3; ++i) EXPECT_LE(displacement(tracked), displacement(i));
  EXPECT_NE(tracked, 2);  // never the bystander
}

TEST(OpenPose, LayoutGuessTellsBody25FromBody25b) {
  // A BODY_25 person: MidHip (8) exactly between RHip (9) and LHip (12).
  OpenPosePerson p;
  p.keypoints = Eigen::Matrix3Xd::Zero(3, 25);
  p.keypoints.col(9) << 100, 200, 0.9;
  p.keypoints.col(12) << 140, 200, 0.9;
  p.keypoints.col(8) << 121, 202, 0.9;
  EXPECT_EQ(GuessOpenPoseLayout(25, {&p})->id(), "openpose_body25");
  p.keypoints.col(8) << 60, 120, 0.9;  // far away: BODY_25B's right elbow
  EXPECT_EQ(GuessOpenPoseLayout(25, {&p})->id(), "openpose_body25b");
  EXPECT_EQ(GuessOpenPoseLayout(18, {})->id(), "coco18");
  KINEMO_EXPECT_THROW_MSG(GuessOpenPoseLayout(24, {}), InvalidArgument, "24 keypoints per person match no OpenPose model");
}

TEST(OpenPose, EmptyFramesAreMissingNotDropped) {
  std::vector<OpenPoseFrameText> frames = {
      {"f0", R"({"people": [{"pose_keypoints_2d": [1,2,0.5, 3,4,0.5, 5,6,0.5, 7,8,0.5, 9,10,0.5, 11,12,0.5, 13,14,0.5, 15,16,0.5, 17,18,0.5, 19,20,0.5, 21,22,0.5, 23,24,0.5, 25,26,0.5, 27,28,0.5, 29,30,0.5, 31,32,0.5, 33,34,0.5, 35,36,0]}]})"},
      {"f1", R"({"version": 1.3, "people": []})"}};
  ReadOptions options;
  options.rate_hz = 25.0;
  const Motion m = ParseOpenPoseFrames(frames, "mem", options);
  EXPECT_EQ(m.layout().id(), "coco18");
  ASSERT_EQ(m.num_frames(), 2);
  EXPECT_EQ(m.CountMissing(), 1 + 18);  // keypoint 17 has c = 0; frame 1 is empty
  EXPECT_DOUBLE_EQ(m.time_s(1), 0.04);
  EXPECT_EQ(m.metadata.extra.count("rate_assumed"), 0u);
}

}  // namespace
}  // namespace kinemo::io
