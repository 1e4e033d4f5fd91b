// Internal to the fit module: shared by the first bone-length estimate
// (kinematic_model.cc) and its re-estimation against the fit (fit_motion.cc).
#pragma once

#include <vector>

#include "kinemo/core/layout.h"
#include "kinemo/fit/kinematic_model.h"

namespace kinemo::fit::internal {

// Left/right bone lengths averaged (lengths indexed by child joint), only where the
// parents mirror too or are the same central joint.
inline std::vector<double> AverageMirroredBoneLengths(const SkeletonLayout& layout,
                                                      const std::vector<double>& lengths) {
  const std::vector<int> mirror = MirroredJoints(layout);
  std::vector<double> symmetric = lengths;
  for (int j = 0; j < static_cast<int>(lengths.size()); ++j) {
    const int m = mirror[j];
    if (m < 0 || layout.parent(j) < 0 || layout.parent(m) < 0) continue;
    const int pj = layout.parent(j), pm = layout.parent(m);
    if (pj != pm && mirror[pj] != pm) continue;
    symmetric[j] = 0.5 * (lengths[j] + lengths[m]);
  }
  return symmetric;
}

}  // namespace kinemo::fit::internal
