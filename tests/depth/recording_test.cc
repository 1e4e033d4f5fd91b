#include "kinemo/depth/recording.h"

#include <gtest/gtest.h>

#include "kinemo/core/error.h"
#include "test_util.h"

namespace kinemo::depth {
namespace {

namespace fs = std::filesystem;
using testing::ScratchDir;
using testing::WriteFile;

RecordingInfo SmallInfo() {
  RecordingInfo info;
  info.rate_hz = 30.0;
  info.layout = GetLayout("coco17");
  info.calibration.depth_camera = PinholeCamera(32, 24, 30.0, 30.0, 15.5, 11.5, {0.01, 0, 0, 0, 0});
  info.calibration.camera_to_world.translation_m = {0.5, 1.0, 3.0};
  info.metadata["subject"] = "s01";
  return info;
}

Keypoints2D SomeKeypoints(int joints, double shift) {
  Keypoints2D k = Keypoints2D::Undetected(joints);
  for (int j = 0; j < joints; ++j) {
    k.pixels.col(j) << 3.0 + j + shift, 4.5 + 0.25 * j;
    k.confidences[j] = j == 2 ? 0.0 : 0.5 + 0.01 * j;
  }
  return k;
}

void WriteSmallRecording(const fs::path& dir, int frames) {
  RecordingWriter writer(dir, SmallInfo());
  for (int f = 0; f < frames; ++f) {
    DepthImage depth(32, 24);
    depth.set_raw(f, 0, static_cast<std::uint16_t>(1000 + f));
    const Keypoints2D k = SomeKeypoints(17, f);
    writer.WriteFrame(depth, &k);
  }
}

TEST(Recording, WriterAndReaderRoundTrip) {
  ScratchDir dir;
  const fs::path rec = dir.path() / "rec";
  WriteSmallRecording(rec, 3);
  EXPECT_TRUE(fs::exists(rec / "recording.json"));
  EXPECT_TRUE(fs::exists(rec / "depth" / "000002.png"));
  EXPECT_TRUE(fs::exists(rec / "keypoints" / "000001_keypoints.json"));
  ASSERT_TRUE(Recording::IsRecording(rec));
  const Recording r = Recording::Open(rec);
  EXPECT_EQ(r.num_frames(), 3);
  EXPECT_TRUE(r.has_keypoints());
  EXPECT_FALSE(r.has_color());
  EXPECT_EQ(r.info().layout->id(), "coco17");
  EXPECT_DOUBLE_EQ(r.info().rate_hz, 30.0);
  EXPECT_DOUBLE_EQ(r.info().calibration.depth_camera.distortion().k1, 0.01);
  EXPECT_DOUBLE_EQ(r.info().calibration.camera_to_world.translation_m.z(), 3.0);
  EXPECT_EQ(r.info().metadata.at("subject"), "s01");
  EXPECT_EQ(r.ReadDepth(2).raw(2, 0), 1002);
  const Keypoints2D k = r.ReadKeypoints(1, io::PersonSelection::kLargest);
  Keypoints2D expected = SomeKeypoints(17, 1);
  expected.pixels.col(2).setZero();  // undetected: OpenPose writes 0, 0, 0
  EXPECT_NEAR((k.pixels - expected.pixels).norm(), 0.0, 1e-3);
  EXPECT_NEAR((k.confidences - expected.confidences).norm(), 0.0, 1e-3);
  EXPECT_EQ(k.confidences[2], 0.0);
}

TEST(Recording, WriterRefusesToClobber) {
  ScratchDir dir;
  const fs::path rec = dir.path() / "rec";
  WriteSmallRecording(rec, 1);
  KINEMO_EXPECT_THROW_WITH(RecordingWriter(rec, SmallInfo()), IoError, "a recording exists there");
  RecordingWriterOptions overwrite;
  overwrite.overwrite = true;
  { RecordingWriter replaced(rec, SmallInfo(), overwrite); }
  EXPECT_FALSE(fs::exists(rec / "depth" / "000000.png"));
  WriteFile(dir.path() / "other" / "notes.txt", "mine");
  KINEMO_EXPECT_THROW_WITH(RecordingWriter(dir.path() / "other", SmallInfo(), overwrite), IoError,
                           "not empty and not a recording");
  RecordingWriter writer(dir.path() / "w", SmallInfo());
  KINEMO_EXPECT_THROW_WITH(writer.WriteFrame(DepthImage(10, 10), nullptr), InvalidArgument, "depth camera 32x24");
  const Keypoints2D too_few = Keypoints2D::Undetected(5);
  KINEMO_EXPECT_THROW_WITH(writer.WriteFrame(DepthImage(32, 24), &too_few), InvalidArgument, "5 keypoints");
}

class MalformedRecording : public ::testing::Test {
 protected:
  void SetUp() override {
    rec_ = dir_.path() / "rec";
    WriteSmallRecording(rec_, 3);
  }
  void Rewrite(const std::string& from, const std::string& to) {
    std::ifstream in(rec_ / "recording.json");
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const auto at = text.find(from);
    ASSERT_NE(at, std::string::npos) << from;
    text.replace(at, from.size(), to);
    WriteFile(rec_ / "recording.json", text);
  }
  ScratchDir dir_;
  fs::path rec_;
};

TEST_F(MalformedRecording, MissingFolderOrJson) {
  KINEMO_EXPECT_THROW_WITH(Recording::Open(dir_.path() / "nope"), IoError, "no such directory");
  fs::remove(rec_ / "recording.json");
  KINEMO_EXPECT_THROW_WITH(Recording::Open(rec_), IoError, "missing recording.json");
}

TEST_F(MalformedRecording, WrongFormatVersionRateLayout) {
  Rewrite("\"kinemo-recording\"", "\"something-else\"");
  KINEMO_EXPECT_THROW_WITH(Recording::Open(rec_), ParseError, "\"format\": expected \"kinemo-recording\"");
  Rewrite("\"something-else\"", "\"kinemo-recording\"");
  Rewrite("\"version\": 1", "\"version\": 2");
  KINEMO_EXPECT_THROW_WITH(Recording::Open(rec_), ParseError, "version\": 2 is not supported");
  Rewrite("\"version\": 2", "\"version\": 1");
  Rewrite("\"rate_hz\": 30.0", "\"rate_hz\": 0");
  KINEMO_EXPECT_THROW_WITH(Recording::Open(rec_), ParseError, "positive frame rate");
  Rewrite("\"rate_hz\": 0", "\"rate_hz\": 30");
  Rewrite("\"coco17\"", "\"no_such_layout\"");
  KINEMO_EXPECT_THROW_WITH(Recording::Open(rec_), ParseError, "\"layout\"");
  // --layout overrides the file's layout.
  io::ReadOptions options;
  options.layout = GetLayout("coco17");
  EXPECT_EQ(Recording::Open(rec_, options).num_frames(), 3);
}

TEST_F(MalformedRecording, LayoutFileRelativeToTheFolder) {
  WriteFile(rec_ / "my_layout.json",
            R"({"id": "mine", "joints": )" + std::string("[") + [] {
              std::string s;
              for (int j = 0; j < 17; ++j) s += (j ? ",\"j" : "\"j") + std::to_string(j) + "\"";
              return s;
            }() + R"(], "parents": [-1,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0]})");
  Rewrite("\"layout\": \"coco17\"", "\"layout_file\": \"my_layout.json\"");
  const Recording r = Recording::Open(rec_);
  EXPECT_EQ(r.info().layout->id(), "mine");
}

TEST_F(MalformedRecording, FramesMustBeContiguousAndMatchKeypoints) {
  fs::rename(rec_ / "depth" / "000001.png", rec_ / "depth" / "000005.png");
  KINEMO_EXPECT_THROW_WITH(Recording::Open(rec_), ParseError, "000001.png: missing depth frame");
  fs::rename(rec_ / "depth" / "000005.png", rec_ / "depth" / "000001.png");
  fs::remove(rec_ / "keypoints" / "000002_keypoints.json");
  KINEMO_EXPECT_THROW_WITH(Recording::Open(rec_), ParseError, "000002_keypoints.json: missing keypoint file");
  WriteFile(rec_ / "keypoints" / "000002_keypoints.json", "{\"people\": []}");
  WriteFile(rec_ / "keypoints" / "000009_keypoints.json", "{\"people\": []}");
  KINEMO_EXPECT_THROW_WITH(Recording::Open(rec_), ParseError, "keypoint file without a depth frame");
  fs::remove(rec_ / "keypoints" / "000009_keypoints.json");
  const Recording r = Recording::Open(rec_);
  EXPECT_EQ(r.ReadKeypoints(2, io::PersonSelection::kTracked).confidences.sum(), 0.0);
  fs::remove_all(rec_ / "depth");
  fs::create_directories(rec_ / "depth");
  KINEMO_EXPECT_THROW_WITH(Recording::Open(rec_), ParseError, "no depth frames");
}

TEST_F(MalformedRecording, BadFramesFailWhenRead) {
  WriteFile(rec_ / "keypoints" / "000001_keypoints.json", "{\"people\": [{\"pose_keypoints_2d\": [1, 2, 0.5]}]}");
  const Recording r = Recording::Open(rec_);
  KINEMO_EXPECT_THROW_WITH(r.ReadKeypoints(1, io::PersonSelection::kTracked), ParseError,
                           "expected 3 x 17 = 51 values");
  DepthImage wrong(10, 10);
  WriteDepthPng(wrong, rec_ / "depth" / "000002.png");
  KINEMO_EXPECT_THROW_WITH(r.ReadDepth(2), ParseError, "depth image is 10x10 but recording.json's depth_camera is 32x24");
  fs::remove_all(rec_ / "keypoints");
  const Recording no_keypoints = Recording::Open(rec_);
  EXPECT_FALSE(no_keypoints.has_keypoints());
  KINEMO_EXPECT_THROW_WITH(no_keypoints.ReadKeypoints(0, io::PersonSelection::kTracked), IoError,
                           "no keypoints/ folder");
}

std::string TwoPeople() {
  // Person 0: small box, confident; person 1: large box, less confident. Two joints each.
  return R"({"version": 1.3, "people": [
    {"pose_keypoints_2d": [100, 100, 0.9, 110, 120, 0.9]},
    {"pose_keypoints_2d": [300, 100, 0.4, 400, 300, 0.5]}]})";
}

TEST(OpenPoseKeypoints, PersonSelection) {
  const auto largest = ParseOpenPoseKeypoints(TwoPeople(), "k.json", 2, io::PersonSelection::kLargest);
  EXPECT_DOUBLE_EQ(largest.pixels(0, 0), 300.0);
  const auto confident = ParseOpenPoseKeypoints(TwoPeople(), "k.json", 2, io::PersonSelection::kMostConfident);
  EXPECT_DOUBLE_EQ(confident.pixels(0, 0), 100.0);
  Keypoints2D previous = Keypoints2D::Undetected(2);
  previous.pixels.col(0) << 105, 102;
  previous.confidences[0] = 1.0;
  const auto tracked = ParseOpenPoseKeypoints(TwoPeople(), "k.json", 2, io::PersonSelection::kTracked, &previous);
  EXPECT_DOUBLE_EQ(tracked.pixels(0, 0), 100.0);
  const auto untracked = ParseOpenPoseKeypoints(TwoPeople(), "k.json", 2, io::PersonSelection::kTracked);
  EXPECT_DOUBLE_EQ(untracked.pixels(0, 0), 300.0) << "no previous detection: the largest person";
}

TEST(OpenPoseKeypoints, MalformedFiles) {
  KINEMO_EXPECT_THROW_WITH(ParseOpenPoseKeypoints("[1, 2]", "k.json", 2, io::PersonSelection::kLargest), ParseError,
                           "\"people\" array");
  KINEMO_EXPECT_THROW_WITH(ParseOpenPoseKeypoints("{\"people\": [{}]}", "k.json", 2, io::PersonSelection::kLargest),
                           ParseError, "people[0]: missing the \"pose_keypoints_2d\"");
  KINEMO_EXPECT_THROW_WITH(
      ParseOpenPoseKeypoints("{\"people\": [{\"pose_keypoints_2d\": [1, 2, 3, 4, 5, 0.5]}]}", "k.json", 2,
                             io::PersonSelection::kLargest),
      ParseError, "confidence 3 is outside [0, 1]");
  KINEMO_EXPECT_THROW_WITH(
      ParseOpenPoseKeypoints("{\"people\": [{\"pose_keypoints_2d\": [1, null, 0.3, 4, 5, 0.5]}]}", "k.json", 2,
                             io::PersonSelection::kLargest),
      ParseError, "pose_keypoints_2d[1]: expected a finite number");
  KINEMO_EXPECT_THROW_WITH(ParseOpenPoseKeypoints("{\"people\": [", "k.json", 2, io::PersonSelection::kLargest),
                           ParseError, "k.json: at byte");
}

}  // namespace
}  // namespace kinemo::depth
