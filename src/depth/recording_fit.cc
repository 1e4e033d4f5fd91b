#include "kinemo/depth/recording_fit.h"

namespace kinemo::depth {

RecordingDepthObservations LoadDepthObservations(const Recording& recording, const DepthObservationOptions& options) {
  RecordingDepthObservations result;
  const auto& calibration = recording.info().calibration;
  result.owned.reserve(recording.num_frames());
  for (int f = 0; f < recording.num_frames(); ++f) {
    result.owned.push_back(std::make_unique<DepthImageObservation>(
        calibration.depth_camera, calibration.camera_to_world,
        std::make_shared<const DepthImage>(recording.ReadDepth(f)), options));
    result.pointers.push_back(result.owned.back().get());
  }
  return result;
}

RecordingFitResult FitRecording(const Recording& recording, fit::FitOptions fit_options,
                                const RecordingFitOptions& options) {
  RecordingFitResult result;
  result.lifted = LiftRecording(recording, options.lift, &result.lift_summary);
  fit_options.model.min_confidence = options.bone_length_min_confidence;
  if (!options.use_depth_term) {
    result.fit = fit::FitMotion(result.lifted, fit_options);
    return result;
  }
  if (fit_options.depth_surface_offset_m == 0.0) fit_options.depth_surface_offset_m = options.depth_surface_offset_m;
  const RecordingDepthObservations observations = LoadDepthObservations(recording, options.observation);
  result.fit = fit::FitMotion(result.lifted, fit_options, &observations.pointers);
  return result;
}

}  // namespace kinemo::depth
