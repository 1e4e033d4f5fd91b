// Every reader on real sample files (data/README.md): frame and joint counts and a value
// copied from the file by hand, with the documented unit and axis conversion applied.
#include <cmath>

#include "kinemo/io/bvh.h"
#include "kinemo/io/c3d.h"
#include "kinemo/io/motion_io.h"
#include "test_util.h"

namespace kinemo::io {
namespace {

using testing::DataPath;

constexpr double kTol = 1e-9;

void ExpectPosition(const Motion& m, int frame, const std::string& joint, const Eigen::Vector3d& expected,
                    double tol = kTol) {
  const int j = m.layout().JointIndex(joint);
  ASSERT_FALSE(m.is_missing(frame, j)) << joint;
  EXPECT_NEAR((m.position(frame, j) - expected).norm(), 0.0, tol)
      << joint << " at frame " << frame << ": " << m.position(frame, j).transpose();
}

TEST(Readers, UiPrmdKinect) {
  const Motion m = ReadMotion(DataPath("ui-prmd/Segmented_Movements/Kinect/Positions/m01_s01_e01_positions.txt.gz"));
  EXPECT_EQ(m.metadata.source_format, "uiprmd");
  EXPECT_EQ(m.layout().id(), "uiprmd22");
  EXPECT_EQ(m.num_frames(), 73);
  EXPECT_EQ(m.num_joints(), 22);
  // The waist is absolute: (-3.502800, 85.597550, -235.881530) cm.
  ExpectPosition(m, 0, "waist", Eigen::Vector3d(-0.035028, 0.8559755, -2.3588153));
  EXPECT_EQ(m.metadata.subject, "s01");
  EXPECT_EQ(m.metadata.label, "correct");
}

TEST(Readers, KeraalKinectCrlf) {
  const auto path = DataPath("keraal/G3-Kinect-CTK-P1T1-Unknown-C-0.txt");
  ASSERT_NE(ReadFileBytes(path).find("\r\n"), std::string::npos) << "sample must keep CRLF";
  EXPECT_EQ(DetectFormat(path), "keraal_kinect");
  const Motion m = ReadMotion(path);
  EXPECT_EQ(m.layout().id(), "kinect_v2");
  EXPECT_EQ(m.num_frames(), 10);
  EXPECT_DOUBLE_EQ(m.rate_hz(), 30.0);
  ExpectPosition(m, 0, "SpineBase", Eigen::Vector3d(0.314218, -0.552000, 3.070075));
  ExpectPosition(m, 0, "SpineMid", Eigen::Vector3d(0.329507, -0.317089, 3.032240));
  EXPECT_EQ(m.metadata.action, "CTK");
  EXPECT_EQ(m.metadata.subject, "P1");
  EXPECT_EQ(m.metadata.label, "correct");
  // SDK order: the thigh (HipLeft->KneeLeft) is ~0.34 m, as on a person.
  const auto thigh = (m.position(0, 13) - m.position(0, 12)).norm();
  EXPECT_GT(thigh, 0.25);
  EXPECT_LT(thigh, 0.45);
}

TEST(Readers, KeraalViconMillimetresZUp) {
  const auto path = DataPath("keraal/G3-Vicon-CTK-P1T1-Unknown-C-0.txt");
  EXPECT_EQ(DetectFormat(path), "keraal_vicon");
  const Motion m = ReadMotion(path);
  EXPECT_EQ(m.layout().id(), "keraal_vicon17");
  EXPECT_EQ(m.num_frames(), 10);
  EXPECT_DOUBLE_EQ(m.rate_hz(), 60.0);
  // File: 687.672296 -36.125421 674.598052 (mm, Z up) -> (x, z, -y) m.
  ExpectPosition(m, 0, "right_forearm", Eigen::Vector3d(0.687672296, 0.674598052, 0.036125421));
  // Head above the feet once Y is up.
  EXPECT_GT(m.position(0, m.layout().JointIndex("head")).y(),
            m.position(0, m.layout().JointIndex("left_foot")).y() + 0.8);
}

TEST(Readers, KeraalOpenPoseJson2D) {
  const Motion m = ReadMotion(DataPath("keraal/G3-OP-CTK-P1T1-Unknown-C-0.json"));
  EXPECT_EQ(m.metadata.source_format, "keraal_json");
  EXPECT_EQ(m.layout().id(), "coco18");
  EXPECT_EQ(m.num_frames(), 5);
  ExpectPosition(m, 0, "Nose", Eigen::Vector3d(0.40853658536585363, 0.5081521739130435, 0.0));
  EXPECT_TRUE(m.is_missing(0, m.layout().JointIndex("REar")));  // 17 of 18 recorded
  EXPECT_EQ(m.metadata.extra.at("dimensions"), "2");
  EXPECT_EQ(m.metadata.extra.at("coordinates"), "image_normalised");
}

TEST(Readers, KeraalAlphaPoseJson) {
  const Motion m = ReadMotion(DataPath("keraal/G3-AP-CTK-P1T1-Unknown-C-0.json"));
  EXPECT_EQ(m.layout().id(), "coco17");
  EXPECT_EQ(m.num_frames(), 5);
  ExpectPosition(m, 0, "left_shoulder", Eigen::Vector3d(0.4550071656703949, 0.555064857006073, 0.0));
}

TEST(Readers, KeraalBlazePoseJson3D) {
  const Motion m = ReadMotion(DataPath("keraal/G3-BP-CTK-P1T1-Unknown-C-0.json"));
  EXPECT_EQ(m.layout().id(), "mediapipe33");
  EXPECT_EQ(m.num_frames(), 5);
  EXPECT_EQ(m.CountMissing(), 0);
  ExpectPosition(m, 0, "left_shoulder",
                 Eigen::Vector3d(0.6065555810928345, 0.5530232191085815, -0.04226205497980118));
  EXPECT_EQ(m.metadata.extra.at("dimensions"), "3");
}

TEST(Readers, MediaPipeCsvWithPhaseLabels) {
  const auto path = DataPath("mediapipe/squat_test_cut.csv");
  EXPECT_EQ(DetectFormat(path), "mediapipe_csv");
  const Motion m = ReadMotion(path);
  EXPECT_EQ(m.layout().id(), "mediapipe33");
  EXPECT_EQ(m.num_frames(), 20);
  ExpectPosition(m, 0, "nose",
                 Eigen::Vector3d(0.5304626822471619, 0.1400662362575531, -0.25051039457321167));
  EXPECT_NEAR(m.confidence(0, 0), 0.9999897480010986, 1e-12);
  // 9 landmarks in the header: the other 24 are missing in every frame.
  EXPECT_EQ(m.CountMissing(), 20 * 24);
  ASSERT_EQ(m.metadata.frame_labels.size(), 20u);
  EXPECT_EQ(m.metadata.frame_labels[0], "up");
  EXPECT_EQ(m.metadata.frame_labels[19], "down");
  EXPECT_EQ(m.metadata.extra.at("rate_assumed"), "true");
  // Slicing keeps the labels aligned with the frames.
  const Motion tail = m.Slice(10, 20);
  ASSERT_EQ(tail.metadata.frame_labels.size(), 10u);
  EXPECT_EQ(tail.metadata.frame_labels[0], "down");
}

TEST(Readers, MediaPipeCsvErrorLabels) {
  const Motion m = ReadMotion(DataPath("mediapipe/bicep_test_cut.csv"));
  EXPECT_EQ(m.num_frames(), 10);
  for (const auto& l : m.metadata.frame_labels) EXPECT_EQ(l, "C");
}

TEST(Readers, OpenPoseFolderBody25bDetected) {
  const auto dir = DataPath("openpose/cam3_json");
  EXPECT_EQ(DetectFormat(dir), "openpose");
  const Motion m = ReadMotion(dir);
  // The pose2sim demo is BODY_25B (its README); told apart from BODY_25 by the data.
  EXPECT_EQ(m.layout().id(), "openpose_body25b");
  EXPECT_EQ(m.num_frames(), 5);
  ExpectPosition(m, 0, "Nose", Eigen::Vector3d(568.281, 526.287, 0.0));
  EXPECT_NEAR(m.confidence(0, 0), 0.214981, 1e-12);
  EXPECT_EQ(m.metadata.extra.at("coordinates"), "image_pixels");
}

TEST(Readers, OpenPoseSingleFile) {
  const Motion m = ReadMotion(DataPath("openpose/cam3_json/cam03.0000.json"));
  EXPECT_EQ(m.num_frames(), 1);
}

TEST(Readers, BvhCmuScaleAndLayout) {
  const auto path = DataPath("bvh/131_01_10frames.bvh");
  const Motion m = ReadMotion(path);
  EXPECT_EQ(m.layout().id(), "bvh:131_01_10frames");
  EXPECT_EQ(m.num_frames(), 10);
  EXPECT_NEAR(m.rate_hz(), 1.0 / 0.0083333, 1e-9);
  EXPECT_EQ(m.metadata.extra.at("bvh_unit"), "CMU units (1/0.45 inch)");
  const double s = 0.0254 / 0.45;
  ExpectPosition(m, 0, "Hips", Eigen::Vector3d(5.2300, 16.9002, -33.8986) * s);
  // 31 joints plus the end sites with a non-zero offset.
  const BvhDocument doc = ReadBvh(path);
  int kept = 0;
  for (const auto& j : doc.joints) kept += !(j.is_end_site && j.offset.isZero(0.0));
  EXPECT_EQ(doc.joints.size() - [&] { int e = 0; for (const auto& j : doc.joints) e += j.is_end_site; return e; }(), 31u);
  EXPECT_EQ(m.num_joints(), kept);
  // Metric sanity: a CMU leg (hip -> ankle) is ~0.8 m once scaled.
  const double leg = (m.position(0, m.layout().JointIndex("LeftAnkle")) -
                      m.position(0, m.layout().JointIndex("LeftHip"))).norm();
  EXPECT_GT(leg, 0.6);
  EXPECT_LT(leg, 1.0);
}

TEST(Readers, C3dViconFloatIntel) {
  const auto path = DataPath("c3d/Vicon_10frames.c3d");
  const Motion m = ReadMotion(path);
  EXPECT_EQ(m.num_frames(), 10);
  EXPECT_EQ(m.num_joints(), 51);
  EXPECT_DOUBLE_EQ(m.rate_hz(), 100.0);
  EXPECT_EQ(m.layout().joint_name(0), "boite:gauche_ext");
  // (44.1628, -276.862, 675.697) mm, Z up -> (x, z, -y) m; float32 in the file.
  ExpectPosition(m, 0, "boite:gauche_ext",
                 Eigen::Vector3d(44.16278839111328, 675.6968383789062, 276.8619384765625) * 0.001, 1e-9);
  const C3dDocument doc = ParseC3d(ReadFileBytes(path), path.string());
  EXPECT_EQ(doc.processor_type, 84);
  EXPECT_LT(doc.point_scale, 0.0);
  EXPECT_EQ(doc.analog_per_frame, 760);
  EXPECT_EQ(doc.parameters.at("POINT:UNITS").strings.at(0), "mm");
}

TEST(Readers, C3dQualisysFirstFrameAndResiduals) {
  const auto path = DataPath("c3d/Qualisys_10frames.c3d");
  const C3dDocument doc = ParseC3d(ReadFileBytes(path), path.string());
  EXPECT_EQ(doc.first_frame, 705);
  EXPECT_EQ(doc.header_frames, 10);
  EXPECT_EQ(doc.num_points, 55);
  // Residual word 19.0 in float storage: low byte 19 x |scale 0.0762|.
  EXPECT_NEAR(doc.residuals[0][0], 19.0 * 0.07623225450515747, 1e-6);
  const Motion m = C3dToMotion(doc, path.string());
  EXPECT_DOUBLE_EQ(m.rate_hz(), 200.0);
  ExpectPosition(m, 0, "L_IAS",
                 Eigen::Vector3d(-220.12261962890625, 846.3361206054688, -306.4248046875) * 0.001, 1e-9);
  EXPECT_EQ(m.metadata.extra.at("c3d_y_screen"), "-Z");
}

TEST(Readers, C3dTruncatedOptotrak) {
  const auto path = DataPath("c3d/Optotrak.c3d");
  KINEMO_EXPECT_THROW_MSG(ReadMotion(path), ParseError,
                          "truncated: the header announces 1149 frames of 864 bytes from byte 3584, "
                          "the file holds 29 complete frames");
  ReadOptions options;
  options.allow_truncated = true;
  const Motion m = ReadMotion(path, options);
  EXPECT_EQ(m.num_frames(), 29);
  EXPECT_EQ(m.num_joints(), 54);
  EXPECT_EQ(m.metadata.extra.at("truncated"), "header announces 1149 frames, file holds 29");
  // Three points of frame 0 carry the C3D "invalid" residual and are missing.
  int missing = 0;
  for (int j = 0; j < 54; ++j) missing += m.is_missing(0, j);
  EXPECT_EQ(missing, 3);
}

TEST(Readers, TrcPose2Sim) {
  const Motion m = ReadMotion(DataPath("trc/Balancing_for_IK_10frames.trc"));
  EXPECT_EQ(m.num_frames(), 10);
  EXPECT_EQ(m.num_joints(), 21);
  EXPECT_DOUBLE_EQ(m.rate_hz(), 60.0);
  EXPECT_DOUBLE_EQ(m.time_s(0), 2.5166666666666666);
  ExpectPosition(m, 0, "RHip", Eigen::Vector3d(-0.06499776880731617, 0.9015132201416923, -1.400573592601661));
  // Core mapping from the marker names: the pelvis is the midpoint of the hips.
  EXPECT_TRUE(m.CorePosition(0, CoreJoint::kPelvis).has_value());
  EXPECT_TRUE(m.CorePosition(0, CoreJoint::kLeftKnee).has_value());
}

TEST(Readers, GenericTextNeedsLayout) {
  const auto dir = testing::ScratchDir();
  const auto path = dir / "two_frames.txt";
  WriteFileBytes(path, "# comment\r\n0.1 0.2 0.3  1 2 3\r\n0.4 0.5 0.6  4 5 6\r\n");
  KINEMO_EXPECT_THROW_MSG(ReadMotion(path), InvalidArgument, "pass --layout or --layout-file");
  ReadOptions options;
  options.layout = std::make_shared<const SkeletonLayout>("pair", std::vector<std::string>{"a", "b"},
                                                          std::vector<int>{-1, 0});
  options.unit_scale_to_m = 0.001;
  const Motion m = ReadMotion(path, options);
  EXPECT_EQ(m.num_frames(), 2);
  ExpectPosition(m, 1, "b", Eigen::Vector3d(0.004, 0.005, 0.006), 1e-15);
}

TEST(Readers, GenericTextJointPerLine) {
  const auto dir = testing::ScratchDir();
  const auto path = dir / "joints.txt";
  WriteFileBytes(path, "1;2;3;0.5\n4;5;6;1\n\n7;8;9;1\n10;11;12;0\n");
  ReadOptions options;
  options.layout = std::make_shared<const SkeletonLayout>("pair", std::vector<std::string>{"a", "b"},
                                                          std::vector<int>{-1, 0});
  options.text_orientation = "joint";
  const Motion m = ReadMotion(path, options);
  ASSERT_EQ(m.num_frames(), 2);
  EXPECT_DOUBLE_EQ(m.confidence(0, 0), 0.5);
  ExpectPosition(m, 1, "a", Eigen::Vector3d(7, 8, 9));
  EXPECT_TRUE(m.is_missing(1, 1));  // confidence 0
}

}  // namespace
}  // namespace kinemo::io
