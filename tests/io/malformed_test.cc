// Malformed input for every reader: truncated, wrong counts, text in numbers, NaN/inf,
// empty, huge values, wrong layout. Each gives the documented exception and a message
// naming what is wrong (asserted), never a crash (the suite also runs under ASan/UBSan).
#include <cmath>
#include <cstring>
#include <limits>

#include "kinemo/io/angle_table.h"
#include "kinemo/io/bvh.h"
#include "kinemo/io/c3d.h"
#include "kinemo/io/delimited_text.h"
#include "kinemo/io/keraal.h"
#include "kinemo/io/mediapipe_csv.h"
#include "kinemo/io/native_csv.h"
#include "kinemo/io/native_json.h"
#include "kinemo/io/openpose.h"
#include "kinemo/io/trc.h"
#include "kinemo/io/uiprmd.h"
#include "test_util.h"

namespace kinemo::io {
namespace {

// a + b without operator+(const char*, std::string&&), which trips GCC 12's -Wrestrict
// false positive (GCC bug 105329).
std::string Cat(std::string a, std::string_view b) {
  a.append(b);
  return a;
}

std::string Repeat(const std::string& s, int n) {
  std::string out;
  for (int i = 0; i < n; ++i) out += s;
  return out;
}

ReadOptions WithLayout(const char* id) {
  ReadOptions o;
  o.layout = GetLayout(id);
  return o;
}

TEST(Malformed, NativeCsv) {
  const std::string header = "frame,time_s,a_x,a_y,a_z,b_x,b_y,b_z\n";
  ReadOptions pair;
  pair.layout = std::make_shared<const SkeletonLayout>("pair", std::vector<std::string>{"a", "b"}, std::vector<int>{-1, 0});
  KINEMO_EXPECT_THROW_MSG(ParseNativeCsv("", "m.csv"), ParseError, "m.csv:1: empty file");
  KINEMO_EXPECT_THROW_MSG(ParseNativeCsv(header + "0,0,1,2,3,4,5\n", "m.csv", pair), ParseError,
                          "m.csv:2: 7 fields, the header has 8");
  KINEMO_EXPECT_THROW_MSG(ParseNativeCsv(header + "0,0,1,2,x,4,5,6\n", "m.csv", pair), ParseError,
                          "m.csv:2: column 'a_z': 'x' is not a number");
  KINEMO_EXPECT_THROW_MSG(ParseNativeCsv(header + "0,0,1,2,inf,4,5,6\n", "m.csv", pair), ParseError,
                          "'inf' is not a number");
  KINEMO_EXPECT_THROW_MSG(ParseNativeCsv(header + "0,0,nan,2,3,4,5,6\n", "m.csv", pair), ParseError,
                          "has only some of x, y, z");
  KINEMO_EXPECT_THROW_MSG(ParseNativeCsv(header + "0,0,1e300,2,3,4,5,6\n", "m.csv", pair), ParseError,
                          "beyond the plausible range");
  KINEMO_EXPECT_THROW_MSG(ParseNativeCsv(header, "m.csv"), ParseError, "match no registered layout");
  KINEMO_EXPECT_THROW_MSG(ParseNativeCsv(header + "0,0,1,2,3,4,5,6\n", "m.csv", WithLayout("coco17")),
                          ParseError, "joint 'a' is not in layout 'coco17'");
  // NaN in all three is the documented "missing".
  const Motion m = ParseNativeCsv(header + "0,0,nan,nan,nan,4,5,6\n", "m.csv", pair);
  EXPECT_TRUE(m.is_missing(0, 0));
}

TEST(Malformed, NativeJson) {
  const std::string head = R"({"format":"kinemo-motion","version":1,"layout":{"id":"pair","joints":["a","b"],"parents":[-1,0]},"frames":[)";
  KINEMO_EXPECT_THROW_MSG(ParseNativeJson("", "m.json"), ParseError, "m.json: at byte");
  KINEMO_EXPECT_THROW_MSG(ParseNativeJson(head + R"({"t":0,"joints":[[1e999,2,3,1],[1,2,3,1]]}]})", "m.json"),
                          ParseError, "number overflow");
  KINEMO_EXPECT_THROW_MSG(ParseNativeJson(head + R"({"t":0,"joints":[[1,2,3,1]]})", "m.json"), ParseError,
                          "invalid JSON");  // truncated
  KINEMO_EXPECT_THROW_MSG(ParseNativeJson(head + R"({"t":0,"joints":[[1,2,3,1]]}]})", "m.json"), ParseError,
                          "frames[0].joints has 1 entries, layout 'pair' has 2 joints");
  KINEMO_EXPECT_THROW_MSG(ParseNativeJson(head + R"({"t":0,"joints":[[1,"x",3,1],[1,2,3,1]]}]})", "m.json"),
                          ParseError, "frames[0].joints[0][1] must be a number or null");
  KINEMO_EXPECT_THROW_MSG(ParseNativeJson(head + R"({"t":0,"joints":[[1,2,3,1],[1e300,2,3,1]]}]})", "m.json"),
                          ParseError, "frames[0].joints[1][0] = 1e+300 is not a plausible coordinate");
  KINEMO_EXPECT_THROW_MSG(ParseNativeJson(head + R"({"t":0,"joints":[[1,2,3,7],[1,2,3,1]]}]})", "m.json"),
                          ParseError, "must be a confidence in [0, 1]");
  KINEMO_EXPECT_THROW_MSG(ParseNativeJson(head + R"({"t":1,"joints":[[1,2,3],[1,2,3]]},{"t":0,"joints":[[1,2,3],[1,2,3]]}]})", "m.json"),
                          ParseError, "frames[1]: motion: frame 1 time 0 s is before");
  KINEMO_EXPECT_THROW_MSG(ParseNativeJson(R"({"format":"other","version":1})", "m.json"), ParseError,
                          "\"format\" must be \"kinemo-motion\"");
  KINEMO_EXPECT_THROW_MSG(ParseNativeJson(head + "]}", "m.json", WithLayout("coco17")), InvalidArgument,
                          "the file's layout 'pair' has 2 joints, --layout 'coco17' has 17");
}

TEST(Malformed, GenericText) {
  ReadOptions pair;
  pair.layout = std::make_shared<const SkeletonLayout>("pair", std::vector<std::string>{"a", "b"}, std::vector<int>{-1, 0});
  KINEMO_EXPECT_THROW_MSG(ParseDelimitedText("", "t.txt", pair), ParseError, "t.txt: no frames");
  KINEMO_EXPECT_THROW_MSG(ParseDelimitedText("1 2 3 4 5\n", "t.txt", pair), ParseError,
                          "t.txt:1: 5 values, expected 2 joints x 3 or 4 (layout 'pair')");
  KINEMO_EXPECT_THROW_MSG(ParseDelimitedText("1 2 3 4 5 6\n1 2 x 4 5 6\n", "t.txt", pair), ParseError,
                          "t.txt:2: value 3 'x' is not a number");
  KINEMO_EXPECT_THROW_MSG(ParseDelimitedText("1 2 3 4 5 6\n1 2 inf 4 5 6\n", "t.txt", pair), ParseError,
                          "t.txt:2: value 3 is infinite");
  KINEMO_EXPECT_THROW_MSG(ParseDelimitedText("1 2 3 4 5 6\n1 2 1e9 4 5 6\n", "t.txt", pair), ParseError,
                          "beyond the plausible range");
  ReadOptions joint = pair;
  joint.text_orientation = "joint";
  KINEMO_EXPECT_THROW_MSG(ParseDelimitedText("1 2 3\n4 5 6\n\n7 8 9\n", "t.txt", joint), ParseError,
                          "t.txt:4: frame starting here has 1 joint lines, layout 'pair' has 2");
  KINEMO_EXPECT_THROW_MSG(ParseDelimitedText("1 2 3\n", "t.txt", ReadOptions{}), InvalidArgument,
                          "pass --layout or --layout-file");
  joint.text_orientation = "column";
  KINEMO_EXPECT_THROW_MSG(ParseDelimitedText("1 2 3\n", "t.txt", joint), InvalidArgument,
                          "unknown text orientation 'column'");
  const Motion m = ParseDelimitedText("nan nan nan 4 5 6\n", "t.txt", pair);  // NaN = missing
  EXPECT_TRUE(m.is_missing(0, 0));
}

TEST(Malformed, KeraalKinectAndVicon) {
  const std::string row = Repeat("0.1 0.2 0.3 0 0 0 1 ", 25) + "\r\n";
  KINEMO_EXPECT_THROW_MSG(ParseKeraalKinect("", "k.txt"), ParseError, "k.txt: no frames (empty file)");
  KINEMO_EXPECT_THROW_MSG(ParseKeraalKinect(row + row.substr(0, row.size() - 4) + "\r\n", "k.txt"), ParseError,
                          "k.txt:2: 174 values, expected 175 (25 Kinect joints x (x y z qx qy qz qw))");
  KINEMO_EXPECT_THROW_MSG(ParseKeraalKinect(Cat("abc", row.substr(3)), "k.txt"), ParseError,
                          "k.txt:1: value 1 'abc' is not a finite number");
  KINEMO_EXPECT_THROW_MSG(ParseKeraalKinect(Cat("nan", row.substr(3)), "k.txt"), ParseError,
                          "value 1 'nan' is not a finite number");
  KINEMO_EXPECT_THROW_MSG(ParseKeraalKinect(Cat("1e7", row.substr(3)), "k.txt"), ParseError,
                          "beyond the plausible range");
  KINEMO_EXPECT_THROW_MSG(ParseKeraalKinect(row, "k.txt", WithLayout("coco17")), InvalidArgument,
                          "KERAAL Kinect files have the kinect_v2 layout, not 'coco17'");
  const std::string vicon = Repeat("100 200 300 0 0 0 1 ", 17) + "\n";
  KINEMO_EXPECT_THROW_MSG(ParseKeraalVicon(vicon + "1 2\n", "v.txt"), ParseError,
                          "v.txt:2: 2 values, expected 119 (17 Vicon targets");
  KINEMO_EXPECT_THROW_MSG(ParseKeraalVicon(vicon, "v.txt", WithLayout("kinect_v2")), InvalidArgument,
                          "keraal_vicon17 layout, not 'kinect_v2'");
  // (0, 0, 0) is the "not tracked" mark.
  const Motion k = ParseKeraalKinect(Cat("0 0 0", row.substr(11)), "k.txt");
  EXPECT_TRUE(k.is_missing(0, 0));
}

TEST(Malformed, KeraalKeypointJson) {
  KINEMO_EXPECT_THROW_MSG(ParseKeraalKeypointJson("", "p.json"), ParseError, "invalid JSON");
  KINEMO_EXPECT_THROW_MSG(ParseKeraalKeypointJson(R"({"positions": {"1": {"Nose": [1e999, 0.2]}}})", "p.json"),
                          ParseError, "number overflow");
  KINEMO_EXPECT_THROW_MSG(ParseKeraalKeypointJson(R"({"frames": {}})", "p.json"), ParseError,
                          "expected {\"positions\"");
  KINEMO_EXPECT_THROW_MSG(ParseKeraalKeypointJson(R"({"positions": {}})", "p.json"), ParseError, "no frames");
  KINEMO_EXPECT_THROW_MSG(ParseKeraalKeypointJson(R"({"positions": {"abc": {"Nose": [0.1, 0.2]}}})", "p.json"),
                          ParseError, "frame key 'abc' is not a frame number");
  KINEMO_EXPECT_THROW_MSG(ParseKeraalKeypointJson(R"({"positions": {"1": {"Tail": [0.1, 0.2]}}})", "p.json"),
                          ParseError, "joint names match neither COCO-18");
  KINEMO_EXPECT_THROW_MSG(ParseKeraalKeypointJson(R"({"positions": {"1": {"Nose": [0.1]}}})", "p.json"),
                          ParseError, "frame 1: joint 'Nose' must be [x, y] or [x, y, z]");
  KINEMO_EXPECT_THROW_MSG(ParseKeraalKeypointJson(R"({"positions": {"1": {"Nose": [0.1, "x"]}}})", "p.json"),
                          ParseError, "joint 'Nose' value 2 is not a finite number");
  KINEMO_EXPECT_THROW_MSG(ParseKeraalKeypointJson(R"({"positions": {"1": {"Nose": [0.1, 1e300]}}})", "p.json"),
                          ParseError, "joint 'Nose' value 2 is not a finite number");
  KINEMO_EXPECT_THROW_MSG(ParseKeraalKeypointJson(R"({"positions": {"1": {"Neck": [0.1, 0.2], "Nose": [1, 2, 3]}}})", "p.json"),
                          ParseError, "has 3 values, earlier joints had 2");
  KINEMO_EXPECT_THROW_MSG(ParseKeraalKeypointJson(R"({"positions": {"0": {"17": [0.1, 0.2]}}})", "p.json"),
                          ParseError, "joint index '17' outside layout 'coco17'");
  KINEMO_EXPECT_THROW_MSG(ParseKeraalKeypointJson(R"({"positions": {"1": {"Nose": [0.1, 0.2]}}})", "p.json", WithLayout("kinect_v2")),
                          ParseError, "joint 'Nose' is not in layout 'kinect_v2'");
}

TEST(Malformed, MediaPipeCsv) {
  const std::string header = "label,nose_x,nose_y,nose_z,nose_v\n";
  KINEMO_EXPECT_THROW_MSG(ParseMediaPipeCsv("", "mp.csv"), ParseError, "mp.csv:1: empty file");
  KINEMO_EXPECT_THROW_MSG(ParseMediaPipeCsv("label,tail_x\n", "mp.csv"), ParseError,
                          "column 2 'tail_x': expected 'label' or <landmark>_x/_y/_z/_v");
  KINEMO_EXPECT_THROW_MSG(ParseMediaPipeCsv("label,nose_x,nose_y\n", "mp.csv"), ParseError,
                          "landmark 'nose' lacks its _z column");
  KINEMO_EXPECT_THROW_MSG(ParseMediaPipeCsv(header + "C,0.1,0.2\n", "mp.csv"), ParseError,
                          "mp.csv:2: 3 fields, the header has 5");
  KINEMO_EXPECT_THROW_MSG(ParseMediaPipeCsv(header + "C,0.1,x,0.3,1\n", "mp.csv"), ParseError,
                          "mp.csv:2: column 'nose_y': 'x' is not a finite number");
  KINEMO_EXPECT_THROW_MSG(ParseMediaPipeCsv(header + "C,0.1,nan,0.3,1\n", "mp.csv"), ParseError,
                          "'nan' is not a finite number");
  KINEMO_EXPECT_THROW_MSG(ParseMediaPipeCsv(header + "C,0.1,1e300,0.3,1\n", "mp.csv"), ParseError,
                          "'1e300' is not a finite number");
  KINEMO_EXPECT_THROW_MSG(ParseMediaPipeCsv(header + "C,0.1,0.2,0.3,2\n", "mp.csv"), ParseError,
                          "visibility 2 is not in [0, 1]");
  KINEMO_EXPECT_THROW_MSG(ParseMediaPipeCsv(header, "mp.csv"), ParseError, "no frames (header only)");
  KINEMO_EXPECT_THROW_MSG(ParseMediaPipeCsv(header + "C,0.1,0.2,0.3,1\n", "mp.csv", WithLayout("coco17")),
                          InvalidArgument, "mediapipe33 layout, not 'coco17'");
}

TEST(Malformed, OpenPose) {
  auto one = [](const std::string& text) { return std::vector<OpenPoseFrameText>{{"f.json", text}}; };
  KINEMO_EXPECT_THROW_MSG(ParseOpenPoseFrames({}, "dir"), ParseError, "no OpenPose frames");
  // Found by the fuzzer: a number beyond double is nlohmann's out_of_range, not a parse error.
  KINEMO_EXPECT_THROW_MSG(ParseOpenPoseFrames(one(R"({"people": [{"pose_keypoints_2d": [0.72e971, 2, 0.5]}]})"), "dir"),
                          ParseError, "f.json: invalid JSON: [json.exception.out_of_range.406] number overflow");
  KINEMO_EXPECT_THROW_MSG(ParseOpenPoseFrames(one(""), "dir"), ParseError, "f.json: at byte 1: invalid JSON");
  KINEMO_EXPECT_THROW_MSG(ParseOpenPoseFrames(one(R"({"persons": []})"), "dir"), ParseError,
                          "expected an OpenPose frame");
  KINEMO_EXPECT_THROW_MSG(ParseOpenPoseFrames(one(R"({"people": [{"pose_keypoints_2d": [1, 2]}]})"), "dir"),
                          ParseError, "has 2 values, expected 3 per keypoint (x, y, c)");
  KINEMO_EXPECT_THROW_MSG(ParseOpenPoseFrames(one(R"({"people": [{"pose_keypoints_2d": [1, "a", 0.5]}]})"), "dir"),
                          ParseError, "people[0].pose_keypoints_2d[1] is not a number");
  KINEMO_EXPECT_THROW_MSG(ParseOpenPoseFrames(one(R"({"people": [{"pose_keypoints_2d": [1, 1e300, 0.5]}]})"), "dir"),
                          ParseError, "is not a plausible value");
  KINEMO_EXPECT_THROW_MSG(ParseOpenPoseFrames(one(R"({"people": [{"pose_keypoints_2d": [1, 2, 3]}]})"), "dir"),
                          ParseError, "confidence 3 is not in [0, 1]");
  KINEMO_EXPECT_THROW_MSG(ParseOpenPoseFrames(one(R"({"people": [{"pose_keypoints_2d": [1, 2, 0.5]}]})"), "dir"),
                          InvalidArgument, "1 keypoints per person match no OpenPose model");
  KINEMO_EXPECT_THROW_MSG(ParseOpenPoseFrames(one(R"({"people": []})"), "dir"), ParseError, "no person in any frame");
  const std::string p18 = Cat("[", Repeat("1, 2, 0.5, ", 17)) + "1, 2, 0.5]";
  KINEMO_EXPECT_THROW_MSG(ParseOpenPoseFrames(one(R"({"people": [{"pose_keypoints_2d": )" + p18 + "}]}"), "dir",
                                              WithLayout("coco17")),
                          InvalidArgument, "people have 18 keypoints, layout 'coco17' has 17 joints");
  KINEMO_EXPECT_THROW_MSG(ParseOpenPoseFrames({{"a", R"({"people": [{"pose_keypoints_2d": )" + p18 + "}]}"},
                                               {"b", R"({"people": [{"pose_keypoints_2d": [1, 2, 0.5]}]})"}},
                                              "dir"),
                          ParseError, "b: a person has 1 keypoints, earlier people had 18");
}

TEST(Malformed, Bvh) {
  const std::string hierarchy =
      "HIERARCHY\nROOT r\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zrotation\n JOINT c\n {\n"
      "  OFFSET 0 1 0\n  CHANNELS 1 Xrotation\n  End Site\n  {\n   OFFSET 0 1 0\n  }\n }\n}\n";
  const std::string motion_head = "MOTION\nFrames: 2\nFrame Time: 0.1\n";
  KINEMO_EXPECT_THROW_MSG(ParseBvh("", "b.bvh"), ParseError, "b.bvh:1: expected 'HIERARCHY' (not a BVH file)");
  KINEMO_EXPECT_THROW_MSG(ParseBvh(hierarchy.substr(0, 60), "b.bvh"), ParseError, "no 'MOTION' section (truncated file?)");
  KINEMO_EXPECT_THROW_MSG(ParseBvh(hierarchy + motion_head + "1 2 3 4\n", "b.bvh"), ParseError,
                          "b.bvh:17: header says 2 frames but only 1 lines follow (truncated file?)");
  KINEMO_EXPECT_THROW_MSG(ParseBvh(hierarchy + motion_head + "1 2 3\n1 2 3 4\n", "b.bvh"), ParseError,
                          "b.bvh:19: 3 values, the hierarchy has 4 channels");
  KINEMO_EXPECT_THROW_MSG(ParseBvh(hierarchy + motion_head + "1 2 x 4\n1 2 3 4\n", "b.bvh"), ParseError,
                          "b.bvh:19: value 3 'x' is not a finite number");
  KINEMO_EXPECT_THROW_MSG(ParseBvh(hierarchy + motion_head + "1 2 nan 4\n1 2 3 4\n", "b.bvh"), ParseError,
                          "value 3 'nan' is not a finite number");
  KINEMO_EXPECT_THROW_MSG(ParseBvh(hierarchy + motion_head + "1 2 1e300 4\n1 2 3 4\n", "b.bvh"), ParseError,
                          "value 3 '1e300' is not a finite number within +-1e+09");
  KINEMO_EXPECT_THROW_MSG(ParseBvh(hierarchy + "MOTION\nFrames: 1\nFrame Time: 0\n1 2 3 4\n", "b.bvh"), ParseError,
                          "b.bvh:18: frame time 0 must be > 0");
  std::string bad_channel = hierarchy;
  bad_channel.replace(bad_channel.find("Xrotation"), 9, "Wrotation");
  KINEMO_EXPECT_THROW_MSG(ParseBvh(bad_channel + motion_head, "b.bvh"), ParseError,
                          "b.bvh:9: unknown channel 'Wrotation'");
  std::string bad_offset = hierarchy;
  bad_offset.replace(bad_offset.find("OFFSET 0 1 0"), 12, "OFFSET 0 one 0");
  KINEMO_EXPECT_THROW_MSG(ParseBvh(bad_offset + motion_head, "b.bvh"), ParseError,
                          "b.bvh:8: expected a finite number, found 'one'");
  const BvhDocument doc = ParseBvh(hierarchy + motion_head + "1 2 3 4\n1 2 3 4\n", "b.bvh");
  KINEMO_EXPECT_THROW_MSG(BvhToMotion(doc, "b.bvh", WithLayout("coco17")), InvalidArgument,
                          "the BVH hierarchy does not match layout 'coco17'");
}

std::string C3dSample() { return testing::ReadData("c3d/Vicon_10frames.c3d"); }

TEST(Malformed, C3d) {
  KINEMO_EXPECT_THROW_MSG(ParseC3d("", "x.c3d"), ParseError, "x.c3d: at byte 0: 0 bytes is shorter than the 512-byte C3D header");
  std::string bytes = C3dSample();
  std::string wrong_key = bytes;
  wrong_key[1] = 0x20;
  KINEMO_EXPECT_THROW_MSG(ParseC3d(wrong_key, "x.c3d"), ParseError, "at byte 1: header key byte is 32, expected 80");
  std::string dec = bytes;
  dec[512 + 3] = 85;
  KINEMO_EXPECT_THROW_MSG(ParseC3d(dec, "x.c3d"), ParseError, "processor type 85 (DEC, VAX floats) is not supported");
  KINEMO_EXPECT_THROW_MSG(ParseC3d(bytes.substr(0, 700), "x.c3d"), ParseError, "file ends (at byte 700) inside");
  KINEMO_EXPECT_THROW_MSG(ParseC3d(bytes.substr(0, bytes.size() - 5000), "x.c3d"), ParseError,
                          "truncated: the header announces 10 frames");
  std::string zero_rate = bytes;
  std::memset(zero_rate.data() + 20, 0, 4);
  // POINT:RATE (100) still gives the rate; a file without either would fail:
  EXPECT_NO_THROW(ParseC3d(zero_rate, "x.c3d"));
  // NaN / inf / huge floats in point data are missing points, not garbage.
  const C3dDocument good = ParseC3d(bytes, "x.c3d");
  const std::size_t data = (static_cast<unsigned char>(bytes[16]) - 1) * 512;
  std::string bad_values = bytes;
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity(), huge = 1e30f;
  std::memcpy(bad_values.data() + data, &nan, 4);
  std::memcpy(bad_values.data() + data + 16, &inf, 4);
  std::memcpy(bad_values.data() + data + 32, &huge, 4);
  const Motion m = C3dToMotion(ParseC3d(bad_values, "x.c3d"), "x.c3d");
  EXPECT_TRUE(m.is_missing(0, 0));
  EXPECT_TRUE(m.is_missing(0, 1));
  EXPECT_TRUE(m.is_missing(0, 2));
  EXPECT_FALSE(m.is_missing(0, 3));
  KINEMO_EXPECT_THROW_MSG(C3dToMotion(good, "x.c3d", WithLayout("coco17")), InvalidArgument,
                          "51 points, layout 'coco17' has 17 joints");
  ReadOptions sideways;
  sideways.vertical_axis = "up";
  KINEMO_EXPECT_THROW_MSG(C3dToMotion(good, "x.c3d", sideways), InvalidArgument, "vertical axis 'UP' is not one of");
}

TEST(Malformed, Trc) {
  const std::string head =
      "PathFileType\t4\t(X/Y/Z)\tx.trc\nDataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\n60\t60\t1\t2\tmm\n"
      "Frame#\tTime\tA\t\t\tB\t\t\n\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n";
  KINEMO_EXPECT_THROW_MSG(ParseTrc("", "x.trc"), ParseError, "a TRC file needs 5 header lines");
  KINEMO_EXPECT_THROW_MSG(ParseTrc("a\nb\nc\nd\ne\n", "x.trc"), ParseError, "x.trc:1: expected 'PathFileType'");
  std::string three = head;
  three.replace(three.find("60\t60\t1\t2"), 9, "60\t60\t1\t3");
  KINEMO_EXPECT_THROW_MSG(ParseTrc(three, "x.trc"), ParseError, "x.trc:4: 2 marker names, NumMarkers says 3");
  KINEMO_EXPECT_THROW_MSG(ParseTrc(head, "x.trc"), ParseError, "no frames after the header");
  KINEMO_EXPECT_THROW_MSG(ParseTrc(head + "1\t0\t1\t2\tx\t4\t5\t6\n", "x.trc"), ParseError,
                          "x.trc:6: marker 'A' Z: 'x' is not a number");
  KINEMO_EXPECT_THROW_MSG(ParseTrc(head + "1\t0\t1\t2\tinf\t4\t5\t6\n", "x.trc"), ParseError, "'inf' is not a number");
  KINEMO_EXPECT_THROW_MSG(ParseTrc(head + "1\t0\t1\t2\t3e12\t4\t5\t6\n", "x.trc"), ParseError, "wrong units?");
  KINEMO_EXPECT_THROW_MSG(ParseTrc(head + "1\t0\t1\t2\t3\t4\t5\t6\t7\n", "x.trc"), ParseError,
                          "9 fields, expected 8 (Frame#, Time, 2 markers x 3)");
  KINEMO_EXPECT_THROW_MSG(ParseTrc(head + "1\t0\t1\t2\t3\t4\t5\t6\n", "x.trc", WithLayout("coco17")),
                          InvalidArgument, "2 markers, layout 'coco17' has 17 joints");
  const Motion m = ParseTrc(head + "1\t0\t1\t2\t3\n", "x.trc");  // trailing marker cut off = missing
  EXPECT_TRUE(m.is_missing(0, 1));
  EXPECT_NEAR(m.position(0, 0).z(), 0.003, 1e-15);  // mm -> m
}

TEST(Malformed, AngleTable) {
  const std::string head = "t\nnRows=1\nnColumns=2\ninDegrees=yes\nendheader\ntime\tknee\n";
  KINEMO_EXPECT_THROW_MSG(ParseAngleTable("", "a.mot"), ParseError, "no 'endheader' line");
  KINEMO_EXPECT_THROW_MSG(ParseAngleTable(head + "0\t1\t2\n", "a.mot"), ParseError, "a.mot:7: 3 values, the header has 2");
  KINEMO_EXPECT_THROW_MSG(ParseAngleTable(head + "0\tx\n", "a.mot"), ParseError, "a.mot:7: column 2 'x' is not a number");
  KINEMO_EXPECT_THROW_MSG(ParseAngleTable(head + "0\tinf\n", "a.mot"), ParseError, "column 2 'inf' is not a number");
  KINEMO_EXPECT_THROW_MSG(ParseAngleTable(head + "0\t1\n1\t2\n", "a.mot"), ParseError, "nRows=1 but 2 rows follow");
  KINEMO_EXPECT_THROW_MSG(ParseAngleTable("t\nendheader\nangle\tknee\n", "a.mot"), ParseError, "the first column must be 'time'");
  EXPECT_TRUE(std::isnan(ParseAngleTable(head + "0\tNaN\n", "a.mot").values_deg(0, 0)));  // NaN = missing
}

TEST(Malformed, UiPrmd) {
  const std::string row = Repeat("1,", 65) + "1\n";
  KINEMO_EXPECT_THROW_MSG(ReconstructUiPrmd("", row, "u.txt"), ParseError, "u.txt: no frames (empty file)");
  KINEMO_EXPECT_THROW_MSG(ReconstructUiPrmd("1,2,3\n", row, "u.txt"), ParseError, "u.txt:1: 3 values, expected 66 (22 joints x 3)");
  KINEMO_EXPECT_THROW_MSG(ReconstructUiPrmd(Cat("x", row.substr(1)), row, "u.txt"), ParseError, "value 1 'x' is not a finite number");
  KINEMO_EXPECT_THROW_MSG(ReconstructUiPrmd(Cat("nan", row.substr(1)), row, "u.txt"), ParseError, "value 1 'nan' is not a finite number");
  KINEMO_EXPECT_THROW_MSG(ReconstructUiPrmd(row + row, row, "u.txt"), ParseError, "2 position frames but 1 angle frames");
  KINEMO_EXPECT_THROW_MSG(ReconstructUiPrmd(Cat("1e300", row.substr(1)), row, "u.txt"), ParseError,
                          "value 1 = 1e+300 is beyond the plausible range");
  KINEMO_EXPECT_THROW_MSG(ReadUiPrmdKinect(testing::DataPath("ui-prmd/Segmented_Movements/Kinect/Positions/m01_s01_e01_positions.txt.gz"),
                                           WithLayout("kinect_v2")),
                          InvalidArgument, "UI-PRMD Kinect files have the uiprmd22 layout, not 'kinect_v2'");
}

}  // namespace
}  // namespace kinemo::io
