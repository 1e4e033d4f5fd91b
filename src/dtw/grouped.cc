// Per-dimension-group DTW (paper eq. 13: each joint-angle series warped separately).
#include <fmt/format.h>

#include "internal.h"
#include "kinemo/core/error.h"
#include "kinemo/dtw/dtw.h"

namespace kinemo::dtw {

std::vector<DimensionGroup> OneGroupPerColumn(int num_columns) {
  std::vector<DimensionGroup> groups(num_columns);
  for (int k = 0; k < num_columns; ++k) {
    groups[k].name = std::to_string(k);
    groups[k].columns = {k};
  }
  return groups;
}

GroupedDtwResult DtwPerGroup(const SequenceRef& a, const SequenceRef& b,
                             const std::vector<DimensionGroup>& groups,
                             const DtwOptions& options, const std::vector<double>& group_weights) {
  internal::ValidatePair(a, b, options, "first sequence", "second sequence");
  if (groups.empty()) throw InvalidArgument("DtwPerGroup: no dimension groups given");
  if (!group_weights.empty() && group_weights.size() != groups.size())
    throw InvalidArgument(fmt::format("DtwPerGroup: {} group weights for {} groups",
                                      group_weights.size(), groups.size()));
  const int d = static_cast<int>(a.cols());
  GroupedDtwResult result;
  result.groups.reserve(groups.size());
  for (std::size_t g = 0; g < groups.size(); ++g) {
    const DimensionGroup& group = groups[g];
    if (group.columns.empty())
      throw InvalidArgument(fmt::format("DtwPerGroup: group {} ('{}') has no columns", g, group.name));
    std::vector<bool> seen(d, false);
    for (int c : group.columns) {
      if (c < 0 || c >= d)
        throw InvalidArgument(fmt::format(
            "DtwPerGroup: group {} ('{}') names column {} (expected 0..{})", g, group.name, c, d - 1));
      if (seen[c])
        throw InvalidArgument(
            fmt::format("DtwPerGroup: group {} ('{}') lists column {} twice", g, group.name, c));
      seen[c] = true;
    }
    const Eigen::Index k = static_cast<Eigen::Index>(group.columns.size());
    Eigen::MatrixXd ga(a.rows(), k), gb(b.rows(), k);
    DtwOptions group_options = options;
    if (options.dimension_weights.size() != 0) group_options.dimension_weights.resize(k);
    for (Eigen::Index c = 0; c < k; ++c) {
      ga.col(c) = a.col(group.columns[c]);
      gb.col(c) = b.col(group.columns[c]);
      if (options.dimension_weights.size() != 0)
        group_options.dimension_weights[c] = options.dimension_weights[group.columns[c]];
    }
    result.groups.push_back(internal::RunDtw(ga, gb, group_options, /*want_length=*/true));
    const double weight = group_weights.empty() ? 1.0 : group_weights[g];
    result.weighted_normalized_sum += weight * result.groups.back().normalized_distance;
  }
  return result;
}

}  // namespace kinemo::dtw
