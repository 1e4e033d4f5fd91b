// UI-PRMD Kinect reconstruction (docs/FORMATS.md, "UI-PRMD"): forward kinematics is right
// (each reconstructed bone is exactly as long as that frame's source offset, which itself
// varies by 3-17% over a recording), and the documented convention keeps the feet of a
// deep squat stiller than every alternative convention.
#include <algorithm>
#include <array>
#include <cstdio>
#include <cmath>
#include <numbers>

#include <Eigen/Geometry>
#include <fmt/format.h>

#include "kinemo/io/motion_io.h"
#include "kinemo/io/uiprmd.h"
#include "test_util.h"

namespace kinemo::io {
namespace {

using testing::DataPath;

using Table = std::vector<std::vector<double>>;

Table ParseCsvTable(const std::string& text) {
  Table rows;
  for (auto line : SplitLines(text)) {
    if (Trim(line).empty()) continue;
    auto& row = rows.emplace_back();
    for (auto f : SplitFields(line, ",", false)) {
      double v = 0;
      EXPECT_TRUE(ParseDouble(f, &v, false));
      row.push_back(v);
    }
  }
  return rows;
}

std::string PositionsPath(int subject, int repetition) {
  return fmt::format("ui-prmd/Segmented_Movements/Kinect/Positions/m01_s{:02d}_e{:02d}_positions.txt.gz",
                     subject, repetition);
}
std::string AnglesPath(int subject, int repetition) {
  return fmt::format("ui-prmd/Segmented_Movements/Kinect/Angles/m01_s{:02d}_e{:02d}_angles.txt.gz", subject,
                     repetition);
}

TEST(UiPrmd, ReconstructedBoneLengthEqualsThatFramesOffset) {
  const auto offsets = ParseCsvTable(testing::ReadData(PositionsPath(1, 1)));
  const Motion m = ReadMotion(DataPath(PositionsPath(1, 1)));
  ASSERT_EQ(static_cast<int>(offsets.size()), m.num_frames());
  double min_cv = 1e9, max_cv = 0.0;
  for (const auto& bone : m.layout().bones()) {
    const int j = bone.child;
    std::vector<double> lengths;
    for (int f = 0; f < m.num_frames(); ++f) {
      const Eigen::Vector3d offset_cm(offsets[f][3 * j], offsets[f][3 * j + 1], offsets[f][3 * j + 2]);
      const double reconstructed = (m.position(f, j) - m.position(f, bone.parent)).norm();
      ASSERT_NEAR(reconstructed, offset_cm.norm() * 0.01, 1e-12) << "joint " << j << " frame " << f;
      lengths.push_back(offset_cm.norm());
    }
    double mean = 0, var = 0;
    for (double l : lengths) mean += l / lengths.size();
    for (double l : lengths) var += (l - mean) * (l - mean) / lengths.size();
    if (mean > 0) {
      min_cv = std::min(min_cv, std::sqrt(var) / mean);
      max_cv = std::max(max_cv, std::sqrt(var) / mean);
    }
  }
  // The source itself is not rigid (what docs/FORMATS.md reports); nothing to "fix" in FK.
  EXPECT_GT(max_cv, 0.02);
}

// One Euler-order / composition convention for the comparison.
struct Convention {
  std::array<int, 3> order;  // local = R(order[0]) * R(order[1]) * R(order[2])
  bool world_is_parent_times_local;
  bool offset_by_parent_rotation;
};

double FootSpreadCm(const Table& p, const Table& a, const Convention& c) {
  const LayoutPtr layout = GetLayout("uiprmd22");
  const int left_foot = layout->JointIndex("left_foot"), right_foot = layout->JointIndex("right_foot");
  std::vector<Eigen::Vector3d> feet[2];
  for (std::size_t f = 0; f < p.size(); ++f) {
    std::vector<Eigen::Matrix3d> world(22);
    std::vector<Eigen::Vector3d> pos(22);
    for (int j : layout->topological_order()) {
      Eigen::Matrix3d local = Eigen::Matrix3d::Identity();
      for (int axis : c.order)
        local = local * Eigen::AngleAxisd(a[f][3 * j + axis] * std::numbers::pi / 180.0,
                                          Eigen::Vector3d::Unit(axis)).toRotationMatrix();
      const Eigen::Vector3d v(p[f][3 * j], p[f][3 * j + 1], p[f][3 * j + 2]);
      const int parent = layout->parent(j);
      if (parent < 0) {
        world[j] = local;
        pos[j] = v;
        continue;
      }
      world[j] = c.world_is_parent_times_local ? world[parent] * local : local * world[parent];
      pos[j] = pos[parent] + (c.offset_by_parent_rotation ? world[parent] : world[j]) * v;
    }
    feet[0].push_back(pos[left_foot]);
    feet[1].push_back(pos[right_foot]);
  }
  double spread = 0.0;
  for (const auto& series : feet) {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const auto& x : series) mean += x / series.size();
    double var = 0.0;
    for (const auto& x : series) var += (x - mean).squaredNorm() / series.size();
    spread += std::sqrt(var);
  }
  return spread;
}

TEST(UiPrmd, DocumentedConventionKeepsSquatFeetStillest) {
  std::vector<std::pair<Table, Table>> recordings;
  for (int s = 1; s <= 10; ++s)
    for (int e = 1; e <= 2; ++e)
      recordings.emplace_back(ParseCsvTable(testing::ReadData(PositionsPath(s, e))),
                              ParseCsvTable(testing::ReadData(AnglesPath(s, e))));
  const Convention documented{{2, 0, 1}, true, true};  // Rz*Rx*Ry, parent*local, parent's R
  auto total = [&](const Convention& c) {
    double sum = 0.0;
    for (const auto& [p, a] : recordings) sum += FootSpreadCm(p, a, c);
    return sum;
  };
  const double best = total(documented);
  // The reader implements exactly the documented convention.
  const Motion m = ReadMotion(DataPath(PositionsPath(1, 1)));
  const Convention same = documented;
  EXPECT_NEAR(FootSpreadCm(recordings[0].first, recordings[0].second, same) * 0.01,
              [&] {
                double spread = 0.0;
                for (int joint : {16, 20}) {
                  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
                  for (int f = 0; f < m.num_frames(); ++f) mean += m.position(f, joint) / m.num_frames();
                  double var = 0.0;
                  for (int f = 0; f < m.num_frames(); ++f) var += (m.position(f, joint) - mean).squaredNorm() / m.num_frames();
                  spread += std::sqrt(var);
                }
                return spread;
              }(),
              1e-9);
  const std::array<std::array<int, 3>, 6> orders = {{{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}}};
  int alternatives = 0;
  double closest = 1e300;
  for (const auto& order : orders)
    for (bool compose : {true, false})
      for (bool by_parent : {true, false}) {
        const Convention c{order, compose, by_parent};
        if (order == documented.order && compose && by_parent) continue;
        ++alternatives;
        const double spread = total(c);
        closest = std::min(closest, spread);
        EXPECT_GT(spread, best * 1.2) << "order " << order[0] << order[1] << order[2] << " compose "
                                      << compose << " by_parent " << by_parent;
      }
  EXPECT_EQ(alternatives, 23);
  // Per recording, in cm, as docs/FORMATS.md reports them.
  const std::string summary =
      fmt::format("foot spread per recording: documented {:.1f} cm, best alternative {:.1f} cm ({:.2f}x)",
                  best / recordings.size(), closest / recordings.size(), closest / best);
  RecordProperty("foot_spread", summary);
  std::printf("%s\n", summary.c_str());
}

}  // namespace
}  // namespace kinemo::io
