// Every writable format round-trips (one generic suite over ListFormats()), plus the BVH
// document itself (write -> read gives the same document).
#include <cmath>
#include <cstdio>
#include <random>

#include "kinemo/io/bvh.h"
#include "kinemo/io/motion_io.h"
#include "kinemo/io/native_json.h"
#include "test_util.h"

namespace kinemo::io {
namespace {

using testing::DataPath;

// What each writable format keeps (docs/FORMATS.md).
struct Traits {
  bool keeps_missing;
  bool keeps_confidence;
  bool needs_layout_option;  // generic text names no joints
  double position_tolerance_m;
};

Traits TraitsOf(const std::string& id) {
  if (id == "json") return {true, true, false, 0.0};  // shortest round-trip doubles: exact
  if (id == "csv") return {true, true, false, 1e-5};
  if (id == "text") return {true, true, true, 1e-5};
  if (id == "trc") return {true, false, false, 1e-5};
  if (id == "bvh") return {false, false, false, 1e-6};
  ADD_FAILURE() << "writable format '" << id << "' has no round-trip traits; add it here";
  return {};
}

Motion SampleWithGaps() {
  Motion m = ReadMotion(DataPath("ui-prmd/Segmented_Movements/Kinect/Positions/m01_s01_e01_positions.txt.gz"))
                 .Slice(0, 12);
  m.SetMissing(3, 5);
  m.SetMissing(4, 0);
  m.SetPosition(5, 7, m.position(5, 7), 0.25);
  return m;
}

void ExpectSameMotion(const Motion& a, const Motion& b, const Traits& t, const std::string& id) {
  ASSERT_EQ(a.num_frames(), b.num_frames()) << id;
  ASSERT_EQ(a.num_joints(), b.num_joints()) << id;
  EXPECT_EQ(a.layout().joint_names(), b.layout().joint_names()) << id;
  for (int f = 0; f < a.num_frames(); ++f) {
    EXPECT_NEAR(a.time_s(f), b.time_s(f), 1e-9) << id << " frame " << f;
    for (int j = 0; j < a.num_joints(); ++j) {
      ASSERT_EQ(a.is_missing(f, j), b.is_missing(f, j)) << id << " frame " << f << " joint " << j;
      if (a.is_missing(f, j)) continue;
      EXPECT_LE((a.position(f, j) - b.position(f, j)).norm(), t.position_tolerance_m)
          << id << " frame " << f << " joint " << j;
      if (t.keeps_confidence) {
        EXPECT_NEAR(a.confidence(f, j), b.confidence(f, j), 1e-4) << id;
      }
    }
  }
}

class WritableFormat : public ::testing::TestWithParam<std::string> {};

TEST_P(WritableFormat, RoundTripsPositionsTimesAndGaps) {
  const std::string id = GetParam();
  const Traits t = TraitsOf(id);
  std::string extension;
  for (const auto& f : ListFormats())
    if (f.id == id) extension = f.extensions.front();
  const auto path = testing::ScratchDir() / ("motion" + extension);
  const Motion original = t.keeps_missing
                              ? SampleWithGaps()
                              : ReadMotion(DataPath("bvh/131_01_10frames.bvh"));
  WriteMotion(original, path);
  ReadOptions options;
  if (t.needs_layout_option) options.layout = original.layout_ptr();
  const Motion back = ReadMotion(path, options);
  EXPECT_EQ(back.metadata.source_format, id);
  ExpectSameMotion(original, back, t, id);
  EXPECT_NEAR(back.EstimatedRateHz(), original.EstimatedRateHz(), 1e-6 * original.EstimatedRateHz());
  if (id != "bvh") {
    EXPECT_EQ(back.layout().id(), original.layout().id());
  }
}

std::vector<std::string> WritableIds() {
  std::vector<std::string> ids;
  for (const auto& f : ListFormats())
    if (f.can_write) ids.push_back(f.id);
  return ids;
}

INSTANTIATE_TEST_SUITE_P(AllWritable, WritableFormat, ::testing::ValuesIn(WritableIds()),
                         [](const auto& info) { return info.param; });

TEST(WritableFormats, ListIsWhatTheTraitsCover) {
  EXPECT_EQ(WritableIds(), (std::vector<std::string>{"csv", "json", "text", "bvh", "trc"}));
}

TEST(NativeJson, KeepsMetadataFrameLabelsAndCustomLayout) {
  Motion m = ReadMotion(DataPath("mediapipe/squat_test_cut.csv"));
  m.metadata.subject = "s07";
  const Motion back = ParseNativeJson(FormatNativeJson(m), "mem.json");
  EXPECT_EQ(back.metadata.frame_labels, m.metadata.frame_labels);
  EXPECT_EQ(back.metadata.subject, "s07");
  EXPECT_EQ(back.metadata.extra.at("dimensions"), "3");
  EXPECT_EQ(back.metadata.extra.at("origin_source_format"), "mediapipe_csv");
  EXPECT_EQ(back.layout_ptr(), GetLayout("mediapipe33"));  // resolved to the registered layout
  // A custom layout (BVH) travels with its tree and core mapping.
  const Motion bvh = ReadMotion(DataPath("bvh/131_01_10frames.bvh"));
  const Motion bvh_back = ParseNativeJson(FormatNativeJson(bvh), "mem.json");
  EXPECT_EQ(bvh_back.layout().id(), bvh.layout().id());
  EXPECT_EQ(bvh_back.layout().parents(), bvh.layout().parents());
  EXPECT_EQ(bvh_back.layout().rest_offsets().size(), bvh.layout().rest_offsets().size());
  for (int c = 0; c < kNumCoreJoints; ++c) {
    const auto a = bvh.layout().core(static_cast<CoreJoint>(c));
    const auto b = bvh_back.layout().core(static_cast<CoreJoint>(c));
    EXPECT_EQ(a.joint_a, b.joint_a);
    EXPECT_EQ(a.joint_b, b.joint_b);
  }
}

TEST(Bvh, DocumentRoundTripsExactly) {
  const BvhDocument doc = ReadBvh(DataPath("bvh/131_01_10frames.bvh"));
  const BvhDocument back = ParseBvh(FormatBvh(doc), "mem.bvh");
  ASSERT_EQ(back.joints.size(), doc.joints.size());
  for (std::size_t j = 0; j < doc.joints.size(); ++j) {
    EXPECT_EQ(back.joints[j].name, doc.joints[j].name);
    EXPECT_EQ(back.joints[j].parent, doc.joints[j].parent);
    EXPECT_EQ(back.joints[j].offset, doc.joints[j].offset);
    EXPECT_EQ(back.joints[j].channels, doc.joints[j].channels);
    EXPECT_EQ(back.joints[j].is_end_site, doc.joints[j].is_end_site);
  }
  EXPECT_EQ(back.values, doc.values);
  EXPECT_DOUBLE_EQ(back.frame_time_s, doc.frame_time_s);
}

TEST(Bvh, FittedSkeletonDocumentRoundTrips) {
  // The shape the fit module writes: a small tree, arbitrary channel orders, random values.
  BvhDocument doc;
  doc.frame_time_s = 1.0 / 30.0;
  doc.joints = {{"pelvis", -1, {0, 0, 0}, {BvhChannel::kXposition, BvhChannel::kYposition,
                                           BvhChannel::kZposition, BvhChannel::kYrotation,
                                           BvhChannel::kXrotation, BvhChannel::kZrotation}, false},
                {"spine", 0, {0, 0.25, 0.01}, {BvhChannel::kXrotation, BvhChannel::kZrotation, BvhChannel::kYrotation}, false},
                {"head", 1, {0, 0.3, 0}, {BvhChannel::kZrotation, BvhChannel::kXrotation, BvhChannel::kYrotation}, false},
                {"head_end", 2, {0, 0.15, 0}, {}, true},
                {"left_hip", 0, {0.1, -0.05, 0}, {BvhChannel::kZrotation, BvhChannel::kYrotation, BvhChannel::kXrotation}, false},
                {"left_hip_end", 4, {0, -0.42, 0}, {}, true}};
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> angle(-170.0, 170.0);
  doc.values.resize(5, doc.num_channels());
  for (int f = 0; f < 5; ++f)
    for (int c = 0; c < doc.num_channels(); ++c) doc.values(f, c) = angle(rng);
  const BvhDocument exact = ParseBvh(FormatBvh(doc, 17), "mem.bvh");
  EXPECT_EQ(exact.values, doc.values);
  const BvhDocument nine = ParseBvh(FormatBvh(doc), "mem.bvh");
  EXPECT_LT((nine.values - doc.values).cwiseAbs().maxCoeff(), 1e-6);
  // Bone lengths after FK are the offsets' norms (what Blender shows as bone lengths).
  const Eigen::Matrix3Xd p = ForwardKinematics(nine, 3);
  EXPECT_NEAR((p.col(2) - p.col(1)).norm(), 0.3, 1e-12);
  EXPECT_NEAR((p.col(5) - p.col(4)).norm(), 0.42, 1e-12);
}

TEST(Bvh, MotionWithVaryingBonesBecomesRigidSkeleton) {
  // UI-PRMD's reconstructed bones vary a little per frame; as BVH they become constant
  // (mean length), the layout comes back as uiprmd22 and the root is kept exactly.
  const Motion m = ReadMotion(DataPath("ui-prmd/Segmented_Movements/Kinect/Positions/m01_s01_e01_positions.txt.gz"));
  const auto path = testing::ScratchDir() / "squat.bvh";
  WriteMotion(m, path);
  const Motion back = ReadMotion(path);
  EXPECT_EQ(back.layout().id(), "uiprmd22");
  EXPECT_EQ(back.metadata.extra.at("bvh_unit"), "metres");
  for (const auto& s : ComputeBoneLengthStats(back)) EXPECT_LT(s.coefficient_of_variation, 1e-6);
  for (int f = 0; f < m.num_frames(); ++f) EXPECT_LT((back.position(f, 0) - m.position(f, 0)).norm(), 1e-8);
  // Every joint stays within a few centimetres of the source despite the bone changes.
  double worst = 0.0;
  for (int f = 0; f < m.num_frames(); ++f)
    for (int j = 0; j < m.num_joints(); ++j) worst = std::max(worst, (back.position(f, j) - m.position(f, j)).norm());
  EXPECT_LT(worst, 0.15);  // measured 12.4 cm (docs/FORMATS.md): extremities of long chains
  std::printf("UI-PRMD m01_s01_e01 as BVH: worst joint displacement %.1f cm\n", worst * 100.0);
}

}  // namespace
}  // namespace kinemo::io
