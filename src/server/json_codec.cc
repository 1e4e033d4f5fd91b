#include "json_codec.h"

#include <cmath>

#include <fmt/format.h>

namespace kinemo::server::internal {
namespace {

using nlohmann::json;

// Output precision: 0.1 mm for positions and 0.01 deg for angles are far below what any
// capture device resolves, and keep a 25-joint frame result near 1 KiB.
constexpr double kPositionQuantumM = 1e-4;
constexpr double kAngleQuantumDeg = 1e-2;
constexpr double kScoreQuantum = 1e-6;

json Rounded(double value, double quantum) {
  if (!std::isfinite(value)) return nullptr;
  return std::round(value / quantum) * quantum;
}

// Nesting depth of JSON text, outside strings; stops counting once `limit` is exceeded.
int NestingDepth(std::string_view text, int limit) {
  int depth = 0, max_depth = 0;
  bool in_string = false, escaped = false;
  for (const char c : text) {
    if (in_string) {
      if (escaped) escaped = false;
      else if (c == '\\') escaped = true;
      else if (c == '"') in_string = false;
      continue;
    }
    if (c == '"') in_string = true;
    else if (c == '[' || c == '{') {
      max_depth = std::max(max_depth, ++depth);
      if (max_depth > limit) return max_depth;
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return max_depth;
}

double NumberAt(const json& value, std::string_view what) {
  if (!value.is_number())
    throw HttpError(400, "wrong_type", fmt::format("{}: expected a number", what));
  const double number = value.get<double>();
  if (!std::isfinite(number))
    throw HttpError(400, "not_finite", fmt::format("{}: expected a finite number", what));
  return number;
}

}  // namespace

json ErrorBody(int status, std::string_view code, std::string_view message) {
  return {{"error", {{"status", status}, {"code", code}, {"message", message}}}};
}

void CheckJsonDepth(std::string_view text) {
  if (NestingDepth(text, kMaxJsonDepth) > kMaxJsonDepth)
    throw HttpError(400, "too_deep",
                    fmt::format("request body: JSON nested deeper than {} levels", kMaxJsonDepth));
}

json ParseJsonObject(std::string_view body) {
  CheckJsonDepth(body);
  json parsed;
  try {
    parsed = json::parse(body.begin(), body.end());
  } catch (const json::parse_error& e) {
    throw HttpError(400, "malformed_json",
                    fmt::format("request body: at byte {}: malformed JSON ({})", e.byte, e.what()));
  }
  if (!parsed.is_object())
    throw HttpError(400, "expected_object", "request body: expected a JSON object");
  return parsed;
}

std::string RequiredString(const json& object, const char* key) {
  const auto it = object.find(key);
  if (it == object.end())
    throw HttpError(400, "missing_field", fmt::format("request body: missing field \"{}\"", key));
  if (!it->is_string())
    throw HttpError(400, "wrong_type",
                    fmt::format("request body: field \"{}\" must be a string", key));
  return it->get<std::string>();
}

std::vector<stream::FrameInput> ParseFrames(const json& body, const SkeletonLayout& layout,
                                            int max_frames) {
  const auto frames_it = body.find("frames");
  if (frames_it == body.end() || !frames_it->is_array())
    throw HttpError(400, "missing_field", "request body: expected \"frames\": [...]");
  const json& frames = *frames_it;
  if (frames.empty()) throw HttpError(400, "empty", "request body: \"frames\" is empty");
  if (static_cast<int>(frames.size()) > max_frames)
    throw HttpError(413, "too_many_frames",
                    fmt::format("request body: {} frames, at most {} per request", frames.size(),
                                max_frames));
  const int num_joints = layout.num_joints();
  std::vector<stream::FrameInput> inputs;
  inputs.reserve(frames.size());
  for (std::size_t f = 0; f < frames.size(); ++f) {
    const json& frame = frames[f];
    const std::string where = fmt::format("frames[{}]", f);
    if (!frame.is_object())
      throw HttpError(400, "wrong_type", fmt::format("{}: expected an object", where));
    const auto t_it = frame.find("t");
    if (t_it == frame.end())
      throw HttpError(400, "missing_field", fmt::format("{}: missing \"t\" (seconds)", where));
    const auto joints_it = frame.find("joints");
    if (joints_it == frame.end() || !joints_it->is_array())
      throw HttpError(400, "missing_field", fmt::format("{}: expected \"joints\": [...]", where));
    const json& joints = *joints_it;
    if (static_cast<int>(joints.size()) != num_joints)
      throw HttpError(422, "wrong_layout",
                      fmt::format("{}: {} joints, layout {} has {}", where, joints.size(),
                                  layout.id(), num_joints));
    stream::FrameInput input;
    input.time_s = NumberAt(*t_it, where + ".t");
    input.positions.setConstant(3, num_joints, std::numeric_limits<double>::quiet_NaN());
    input.confidences.setZero(num_joints);
    for (int j = 0; j < num_joints; ++j) {
      const json& joint = joints[j];
      if (joint.is_null()) continue;  // missing
      const std::string joint_where =
          fmt::format("{}.joints[{}] ({})", where, j, layout.joint_name(j));
      if (!joint.is_array() || joint.size() < 3 || joint.size() > 4)
        throw HttpError(400, "wrong_type",
                        fmt::format("{}: expected [x, y, z] or [x, y, z, c] or null", joint_where));
      double confidence = 1.0;
      if (joint.size() == 4) {
        confidence = NumberAt(joint[3], joint_where + " confidence");
        if (confidence < 0.0 || confidence > 1.0)
          throw HttpError(400, "out_of_range",
                          fmt::format("{}: confidence {} outside [0, 1]", joint_where, confidence));
      }
      if (confidence == 0.0) continue;  // missing; positions may be anything, even null
      for (int axis = 0; axis < 3; ++axis)
        input.positions(axis, j) = NumberAt(joint[axis], joint_where);
      input.confidences[j] = confidence;
    }
    inputs.push_back(std::move(input));
  }
  return inputs;
}

json ToJson(const stream::RepetitionResult& repetition) {
  return {{"index", repetition.index},
          {"start_frame", repetition.start_frame},
          {"end_frame", repetition.end_frame},
          {"start_t", repetition.start_time_s},
          {"end_t", repetition.end_time_s},
          {"score", Rounded(repetition.score, kScoreQuantum)},
          {"threshold", Rounded(repetition.threshold, kScoreQuantum)},
          {"verdict", stream::ToString(repetition.verdict)},
          {"mirrored", repetition.mirrored},
          {"feedback", repetition.feedback}};
}

json ToJson(const stream::Event& event) {
  json j = {{"type", stream::ToString(event.type)}, {"frame", event.frame}, {"t", event.time_s}};
  if (event.repetition) j["repetition"] = ToJson(*event.repetition);
  return j;
}

json ToJson(const stream::FrameResult& result) {
  json joints = json::array();
  for (int j = 0; j < result.joints.cols(); ++j) {
    if (!result.joints.col(j).allFinite()) {
      joints.push_back(nullptr);
      continue;
    }
    joints.push_back({Rounded(result.joints(0, j), kPositionQuantumM),
                      Rounded(result.joints(1, j), kPositionQuantumM),
                      Rounded(result.joints(2, j), kPositionQuantumM)});
  }
  json angles = json::array();
  for (const double a : result.angles_deg) angles.push_back(Rounded(a, kAngleQuantumDeg));
  json events = json::array();
  for (const auto& e : result.events) events.push_back(ToJson(e));
  return {{"frame", result.frame},
          {"t", result.time_s},
          {"tracked", result.tracked},
          {"joints", std::move(joints)},
          {"angles", std::move(angles)},
          {"progress", result.progress ? json(Rounded(*result.progress, 1e-3)) : json(nullptr)},
          {"repetitions", result.repetitions},
          {"fit_residual_m", Rounded(result.fit_residual_m, 1e-5)},
          {"events", std::move(events)}};
}

json ToJson(const stream::SessionSummary& summary) {
  json reps = json::array();
  for (const auto& r : summary.repetitions) reps.push_back(ToJson(r));
  int standard = 0;
  for (const auto& r : summary.repetitions) standard += r.verdict == stream::Verdict::kStandard;
  return {{"action", summary.action},
          {"layout", summary.layout},
          {"frames", summary.frames},
          {"tracked_frames", summary.tracked_frames},
          {"repetitions", static_cast<int>(summary.repetitions.size())},
          {"standard_repetitions", standard},
          {"repetition_results", std::move(reps)}};
}

}  // namespace kinemo::server::internal
