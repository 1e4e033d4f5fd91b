// The validation protocol of the skeleton fit (issue "Skeleton fitting", section
// Validation; results in docs/results/fit.md by `kinemo experiment fit`): a documented
// corruption of clean motion capture and the quality measures reported before and after
// fitting.
#pragma once

#include <cstdint>

#include "kinemo/core/motion.h"

namespace kinemo::fit {

// How clean joints are corrupted to look like a depth-camera skeleton tracker's output.
// Applied in this order per frame: bone stretching, Gaussian noise, outliers, missing.
struct CorruptionOptions {
  // Per-frame relative change of every bone's length, Gaussian with this sigma, propagated
  // down the tree (a stretched thigh moves knee and ankle): Kinect joints are not a rigid
  // skeleton; the experiment compares the resulting bone-length CV with real UI-PRMD.
  double bone_stretch_sigma = 0.05;
  // Gaussian noise per axis (metres).
  double noise_sigma_m = 0.02;
  // Fraction of (frame, joint) samples displaced by a random vector of length uniform in
  // [outlier_min_m, outlier_max_m] (tracker swaps and jumps).
  double outlier_fraction = 0.03;
  double outlier_min_m = 0.20;
  double outlier_max_m = 0.50;
  // Fraction of (frame, joint) samples made missing.
  double missing_fraction = 0.05;
  std::uint64_t seed = 1;

  bool IsValid(std::string* error) const;
};

// The corrupted copy of `clean` (same layout, times, metadata). Throws InvalidArgument for
// invalid options.
Motion CorruptMotion(const Motion& clean, const CorruptionOptions& options = {});

// Any motion whose layout has the full core, converted to the Human3.6M 17-joint layout:
// core joints where they exist, the thorax = core neck, neck_nose = midpoint of core neck
// and head. Throws InvalidArgument naming a missing core joint.
Motion ToH36m17(const Motion& motion);

// Mean per-joint position error (metres) between `estimate` and `truth` (same layout and
// frame count) over the samples present in both; `only_where_present` (optional) restricts
// it to samples present in that motion too (e.g. the raw input).
double MeanJointError(const Motion& estimate, const Motion& truth,
                      const Motion* only_where_present = nullptr);
// Mean over bones of the bone-length coefficient of variation.
double MeanBoneLengthCv(const Motion& motion);
// Mean joint acceleration magnitude |p[f+1] - 2 p[f] + p[f-1]| * rate^2 (m/s^2) over
// triples of frames where the joint is present.
double MeanJointAcceleration(const Motion& motion);

}  // namespace kinemo::fit
