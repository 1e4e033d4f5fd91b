// The joint-angle table and its MOT/STO files: write -> read gives the table back.
#include <cmath>
#include <numbers>

#include "kinemo/io/angle_table.h"
#include "test_util.h"

namespace kinemo::io {
namespace {

AngleTable Sample() {
  AngleTable t;
  t.name = "squat_angles";
  t.names = {"knee_angle_r", "hip_flexion_r", "elbow_flex_l"};
  t.times_s = {0.0, 1.0 / 30, 2.0 / 30, 3.0 / 30};
  t.values_deg.resize(4, 3);
  t.values_deg << 0.5, 10, -3.25, 45.125, 20, std::numeric_limits<double>::quiet_NaN(), 90, 30.5, 1e-7, 135.75, 40,
      -179.999;
  return t;
}

void ExpectSame(const AngleTable& a, const AngleTable& b) {
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.names, b.names);
  ASSERT_EQ(a.num_rows(), b.num_rows());
  for (int r = 0; r < a.num_rows(); ++r) {
    EXPECT_NEAR(a.times_s[r], b.times_s[r], 1e-12);
    for (int c = 0; c < a.num_columns(); ++c) {
      if (std::isnan(a.values_deg(r, c))) {
        EXPECT_TRUE(std::isnan(b.values_deg(r, c)));
        continue;
      }
      EXPECT_NEAR(a.values_deg(r, c), b.values_deg(r, c), 1e-6 * std::max(1.0, std::abs(a.values_deg(r, c))));
    }
  }
}

TEST(AngleTable, MotAndStoRoundTrip) {
  const auto dir = testing::ScratchDir();
  const AngleTable t = Sample();
  WriteMot(t, dir / "a.mot");
  WriteSto(t, dir / "a.sto");
  ExpectSame(t, ReadAngleTable(dir / "a.mot"));
  ExpectSame(t, ReadAngleTable(dir / "a.sto"));
  const std::string sto = ReadFileBytes(dir / "a.sto");
  EXPECT_THAT(sto, ::testing::StartsWith("squat_angles\nversion=1\nnRows=4\nnColumns=4\ninDegrees=yes\nendheader\n"
                                         "time\tknee_angle_r\thip_flexion_r\telbow_flex_l\n"));
  EXPECT_THAT(ReadFileBytes(dir / "a.mot"), ::testing::StartsWith("squat_angles\nnRows=4\n"));
}

TEST(AngleTable, RadiansFilesAreConvertedToDegrees) {
  const AngleTable t = ParseAngleTable("x\ninDegrees=no\nendheader\ntime\tq\n0\t3.141592653589793\n", "r.sto");
  EXPECT_NEAR(t.values_deg(0, 0), 180.0, 1e-12);
}

TEST(AngleTable, ValidateRejectsBadTables) {
  AngleTable t = Sample();
  t.names[1] = "knee_angle_r";
  KINEMO_EXPECT_THROW_MSG(t.Validate(), InvalidArgument, "column 'knee_angle_r' repeated");
  t = Sample();
  t.times_s[2] = 0.0;
  KINEMO_EXPECT_THROW_MSG(t.Validate(), InvalidArgument, "row 2 time goes backwards");
  t = Sample();
  t.values_deg(1, 1) = std::numeric_limits<double>::infinity();
  KINEMO_EXPECT_THROW_MSG(FormatAngleTable(t, AngleFileFlavour::kMot), InvalidArgument, "row 1 column 'hip_flexion_r' is infinite");
  t = Sample();
  t.values_deg.resize(2, 3);
  KINEMO_EXPECT_THROW_MSG(t.Validate(), InvalidArgument, "2 x 3 values for 4 times and 3 names");
}

}  // namespace
}  // namespace kinemo::io
