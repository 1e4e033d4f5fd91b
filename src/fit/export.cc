#include "kinemo/fit/export.h"

#include <algorithm>
#include <cmath>

namespace kinemo::fit {

Eigen::Vector3d EulerZyx(const Eigen::Matrix3d& r) {
  const double y = std::asin(std::clamp(-r(2, 0), -1.0, 1.0));
  const double z = std::atan2(r(1, 0), r(0, 0));
  const double x = std::atan2(r(2, 1), r(2, 2));
  return {z, y, x};
}

io::BvhDocument FittedSkeletonBvh(const FitResult& result) {
  const KinematicModel& model = *result.model;
  const SkeletonLayout& layout = model.layout();
  io::BvhDocument doc;
  using io::BvhChannel;
  // Depth-first order as BVH requires: model joint -> BVH joint index.
  std::vector<int> bvh_of(model.num_joints(), -1);
  std::vector<int> model_of;
  std::vector<int> stack = {layout.root()};
  while (!stack.empty()) {
    const int j = stack.back();
    stack.pop_back();
    io::BvhJoint joint;
    joint.name = layout.joint_name(j);
    joint.parent = model.joint(j).parent >= 0 ? bvh_of[model.joint(j).parent] : -1;
    joint.offset = model.joint(j).offset;
    if (joint.parent < 0)
      joint.channels = {BvhChannel::kXposition, BvhChannel::kYposition, BvhChannel::kZposition};
    for (auto c : {BvhChannel::kZrotation, BvhChannel::kYrotation, BvhChannel::kXrotation})
      joint.channels.push_back(c);
    bvh_of[j] = static_cast<int>(doc.joints.size());
    doc.joints.push_back(joint);
    model_of.push_back(j);
    const auto& children = layout.children(j);
    if (children.empty()) {
      io::BvhJoint end;
      end.name = joint.name + "_end";
      end.parent = bvh_of[j];
      end.is_end_site = true;
      doc.joints.push_back(end);
      model_of.push_back(-1);
    }
    for (auto it = children.rbegin(); it != children.rend(); ++it) stack.push_back(*it);
  }
  const double rate = result.fitted.rate_hz() > 0 ? result.fitted.rate_hz()
                                                  : result.fitted.EstimatedRateHz();
  doc.frame_time_s = rate > 0 ? 1.0 / rate : 1.0 / 30.0;
  const int frames = static_cast<int>(result.poses.size());
  doc.values = Eigen::MatrixXd::Zero(frames, doc.num_channels());
  Pose last = model.RestPose();
  for (int f = 0; f < frames; ++f) {
    if (result.frames[f].fitted()) last = result.poses[f];
    int column = 0;
    for (std::size_t b = 0; b < doc.joints.size(); ++b) {
      const int j = model_of[b];
      if (j < 0) continue;
      Eigen::Matrix3d local;
      if (model.joint(j).parent < 0) {
        doc.values.block<1, 3>(f, column) = last.root_translation.transpose();
        column += 3;
        local = last.root_rotation;
      } else {
        local = JointLocalRotation(model, j, last.angles);
      }
      doc.values.block<1, 3>(f, column) = (EulerZyx(local) * (180.0 / AngleDof::kPi)).transpose();
      column += 3;
    }
  }
  doc.Validate();
  return doc;
}

io::AngleTable FittedAngleTable(const FitResult& result) {
  io::AngleTable table;
  table.name = "kinemo_fit";
  table.names = AngleColumnNames(*result.model);
  const int frames = static_cast<int>(result.poses.size());
  table.times_s = result.fitted.times();
  table.values_deg.resize(frames, static_cast<int>(table.names.size()));
  for (int f = 0; f < frames; ++f) {
    if (result.frames[f].fitted())
      table.values_deg.row(f) = AngleRow(*result.model, result.poses[f]).transpose();
    else
      table.values_deg.row(f).setConstant(std::nan(""));
  }
  return table;
}

}  // namespace kinemo::fit
