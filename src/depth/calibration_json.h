// Internal: JSON (de)serialisation of calibration objects, shared by calibration_io.cc and
// recording.cc so recording.json has one parser.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "kinemo/depth/camera.h"

namespace kinemo::depth::internal {

// Each throws ParseError(source, whole file, "<key path>: expected ...").
double JsonNumber(const nlohmann::json& object, const std::string& key, const std::string& where,
                  const std::string& source);
PinholeCamera CameraFromJson(const nlohmann::json& object, const std::string& where,
                             const std::string& source);
RigidTransform TransformFromJson(const nlohmann::json& object, const std::string& where,
                                 const std::string& source);
CameraCalibration CalibrationFromJson(const nlohmann::json& root, const std::string& source);
// Parses text to JSON, mapping syntax errors to ParseError with the byte offset.
nlohmann::json ParseJsonText(const std::string& text, const std::string& source);

nlohmann::json CameraToJson(const PinholeCamera& camera);
nlohmann::json TransformToJson(const RigidTransform& transform);
void CalibrationToJson(const CameraCalibration& calibration, nlohmann::json* root);

}  // namespace kinemo::depth::internal
