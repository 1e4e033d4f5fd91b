// Calibration files: the recording.json keys (docs/FORMATS.md) and OpenCV's FileStorage
// YAML/XML calibration files.
#include <cmath>
#include <filesystem>

#include <fmt/format.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "calibration_json.h"
#include "kinemo/core/error.h"
#include "kinemo/depth/camera.h"

namespace kinemo::depth {
namespace internal {
namespace {

[[noreturn]] void Fail(const std::string& source, const std::string& what) {
  throw ParseError(source, FileLocation{}, what);
}

const nlohmann::json& Member(const nlohmann::json& object, const std::string& key,
                             const std::string& where, const std::string& source) {
  if (!object.is_object()) Fail(source, fmt::format("\"{}\": expected a JSON object", where));
  auto it = object.find(key);
  if (it == object.end()) Fail(source, fmt::format("\"{}\": missing key \"{}\"", where, key));
  return *it;
}

}  // namespace

nlohmann::json ParseJsonText(const std::string& text, const std::string& source) {
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    throw ParseError(source, FileLocation{0, static_cast<std::int64_t>(e.byte)},
                     fmt::format("invalid JSON ({})", e.what()));
  }
}

double JsonNumber(const nlohmann::json& object, const std::string& key, const std::string& where,
                  const std::string& source) {
  const auto& value = Member(object, key, where, source);
  if (!value.is_number() || !std::isfinite(value.get<double>()))
    Fail(source, fmt::format("\"{}.{}\": expected a finite number, got {}", where, key, value.dump()));
  return value.get<double>();
}

PinholeCamera CameraFromJson(const nlohmann::json& object, const std::string& where,
                             const std::string& source) {
  if (!object.is_object()) Fail(source, fmt::format("\"{}\": expected a JSON object", where));
  auto integer = [&](const char* key) {
    const double v = JsonNumber(object, key, where, source);
    if (v != std::floor(v) || v <= 0 || v > 1e6)
      Fail(source, fmt::format("\"{}.{}\": expected a positive whole number of pixels, got {}", where,
                               key, v));
    return static_cast<int>(v);
  };
  const int width = integer("width");
  const int height = integer("height");
  const double fx = JsonNumber(object, "fx", where, source);
  const double fy = JsonNumber(object, "fy", where, source);
  const double cx = JsonNumber(object, "cx", where, source);
  const double cy = JsonNumber(object, "cy", where, source);
  if (fx <= 0 || fy <= 0)
    Fail(source, fmt::format("\"{}\": focal lengths fx, fy must be positive (got {}, {})", where, fx, fy));
  BrownConradyDistortion distortion;
  if (auto it = object.find("distortion"); it != object.end()) {
    if (!it->is_array() || (it->size() != 4 && it->size() != 5 && it->size() != 0))
      Fail(source, fmt::format("\"{}.distortion\": expected [k1, k2, p1, p2, k3] (4 or 5 numbers), got {}",
                               where, it->dump()));
    double k[5] = {0, 0, 0, 0, 0};
    for (std::size_t i = 0; i < it->size(); ++i) {
      if (!(*it)[i].is_number() || !std::isfinite((*it)[i].get<double>()))
        Fail(source, fmt::format("\"{}.distortion[{}]\": expected a finite number", where, i));
      k[i] = (*it)[i].get<double>();
    }
    distortion = {k[0], k[1], k[2], k[3], k[4]};
  }
  try {
    return PinholeCamera(width, height, fx, fy, cx, cy, distortion);
  } catch (const InvalidArgument& e) {
    Fail(source, fmt::format("\"{}\": {}", where, e.what()));
  }
}

RigidTransform TransformFromJson(const nlohmann::json& object, const std::string& where,
                                 const std::string& source) {
  const auto& rotation = Member(object, "rotation", where, source);
  const auto& translation = Member(object, "translation_m", where, source);
  RigidTransform t;
  auto number = [&](const nlohmann::json& v, const std::string& key) {
    if (!v.is_number() || !std::isfinite(v.get<double>()))
      Fail(source, fmt::format("\"{}.{}\": expected a finite number, got {}", where, key, v.dump()));
    return v.get<double>();
  };
  // Accept a 3x3 nested array (documented) or 9 numbers in row-major order.
  if (rotation.is_array() && rotation.size() == 3) {
    for (int r = 0; r < 3; ++r) {
      if (!rotation[r].is_array() || rotation[r].size() != 3)
        Fail(source, fmt::format("\"{}.rotation\": expected a 3x3 array of rows", where));
      for (int c = 0; c < 3; ++c) t.rotation(r, c) = number(rotation[r][c], "rotation");
    }
  } else if (rotation.is_array() && rotation.size() == 9) {
    for (int i = 0; i < 9; ++i) t.rotation(i / 3, i % 3) = number(rotation[i], "rotation");
  } else {
    Fail(source, fmt::format("\"{}.rotation\": expected a 3x3 array of rows, got {}", where,
                             rotation.dump()));
  }
  if (!translation.is_array() || translation.size() != 3)
    Fail(source, fmt::format("\"{}.translation_m\": expected [x, y, z] in metres, got {}", where,
                             translation.dump()));
  for (int i = 0; i < 3; ++i) t.translation_m[i] = number(translation[i], "translation_m");
  try {
    t.Validate(where);
  } catch (const InvalidArgument& e) {
    Fail(source, e.what());
  }
  return t;
}

CameraCalibration CalibrationFromJson(const nlohmann::json& root, const std::string& source) {
  CameraCalibration calibration;
  calibration.depth_camera =
      CameraFromJson(Member(root, "depth_camera", "recording", source), "depth_camera", source);
  if (auto it = root.find("color_camera"); it != root.end() && !it->is_null())
    calibration.color_camera = CameraFromJson(*it, "color_camera", source);
  if (auto it = root.find("depth_to_color"); it != root.end() && !it->is_null())
    calibration.depth_to_color = TransformFromJson(*it, "depth_to_color", source);
  if (auto it = root.find("camera_to_world"); it != root.end() && !it->is_null())
    calibration.camera_to_world = TransformFromJson(*it, "camera_to_world", source);
  else
    Fail(source, "\"recording\": missing key \"camera_to_world\" (the depth camera's pose in the "
                 "world frame; identity = world is the camera frame)");
  return calibration;
}

nlohmann::json CameraToJson(const PinholeCamera& camera) {
  const auto& d = camera.distortion();
  return {{"width", camera.width()}, {"height", camera.height()}, {"fx", camera.fx()},
          {"fy", camera.fy()},       {"cx", camera.cx()},         {"cy", camera.cy()},
          {"distortion", {d.k1, d.k2, d.p1, d.p2, d.k3}}};
}

nlohmann::json TransformToJson(const RigidTransform& transform) {
  nlohmann::json rotation = nlohmann::json::array();
  for (int r = 0; r < 3; ++r)
    rotation.push_back({transform.rotation(r, 0), transform.rotation(r, 1), transform.rotation(r, 2)});
  return {{"rotation", rotation},
          {"translation_m",
           {transform.translation_m.x(), transform.translation_m.y(), transform.translation_m.z()}}};
}

void CalibrationToJson(const CameraCalibration& calibration, nlohmann::json* root) {
  (*root)["depth_camera"] = CameraToJson(calibration.depth_camera);
  if (calibration.color_camera) {
    (*root)["color_camera"] = CameraToJson(*calibration.color_camera);
    (*root)["depth_to_color"] = TransformToJson(calibration.depth_to_color);
  }
  (*root)["camera_to_world"] = TransformToJson(calibration.camera_to_world);
}

}  // namespace internal

CameraCalibration ParseCalibrationJson(const std::string& json_text, const std::string& source_name) {
  return internal::CalibrationFromJson(internal::ParseJsonText(json_text, source_name), source_name);
}

std::string CalibrationToJson(const CameraCalibration& calibration) {
  nlohmann::json root = nlohmann::json::object();
  internal::CalibrationToJson(calibration, &root);
  return root.dump(2);
}

namespace {

cv::FileNode FirstNode(const cv::FileStorage& fs, std::initializer_list<const char*> keys) {
  for (const char* key : keys) {
    cv::FileNode node = fs[key];
    if (!node.empty()) return node;
  }
  return {};
}

// A matrix node: an OpenCV !!opencv-matrix, or the ROS form {rows, cols, data: [...]}, or
// a plain sequence of numbers.
std::vector<double> ReadMatrixValues(const cv::FileNode& node, const std::string& path,
                                     const std::string& key) {
  std::vector<double> values;
  try {
    if (node.isMap() && !node["data"].empty()) {
      // !!opencv-matrix {rows, cols, dt, data} and ROS {rows, cols, data}: data is row-major.
      for (const auto& v : node["data"]) values.push_back(static_cast<double>(v));
    } else if (node.isSeq()) {
      for (const auto& v : node) values.push_back(static_cast<double>(v));
    } else {
      cv::Mat m;
      node >> m;
      m.convertTo(m, CV_64F);
      values.assign(m.begin<double>(), m.end<double>());
    }
  } catch (const cv::Exception& e) {
    if (values.empty())
      throw ParseError(path, FileLocation{}, fmt::format("\"{}\": not a matrix ({})", key, e.what()));
  }
  for (double v : values)
    if (!std::isfinite(v))
      throw ParseError(path, FileLocation{}, fmt::format("\"{}\": values must be finite", key));
  return values;
}

}  // namespace

OpenCvCalibration LoadOpenCvCalibration(const std::string& path, double translation_scale_to_m) {
  if (!std::filesystem::is_regular_file(path))
    throw IoError(fmt::format("{}: cannot open calibration file (no such file)", path));
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::READ))
      throw ParseError(path, FileLocation{}, "not an OpenCV YAML/XML file (cv::FileStorage cannot read it)");
  } catch (const cv::Exception& e) {
    throw ParseError(path, FileLocation{},
                     fmt::format("not a valid OpenCV YAML/XML calibration file: {}", e.msg));
  }
  const cv::FileNode k_node = FirstNode(fs, {"camera_matrix", "cameraMatrix", "K", "M", "M1"});
  if (k_node.empty())
    throw ParseError(path, FileLocation{},
                     "missing the camera matrix (expected key \"camera_matrix\", \"cameraMatrix\" or \"K\")");
  const auto k = ReadMatrixValues(k_node, path, "camera_matrix");
  if (k.size() != 9)
    throw ParseError(path, FileLocation{},
                     fmt::format("\"camera_matrix\": expected 3x3 = 9 values, got {}", k.size()));
  if (std::abs(k[1]) > 1e-9 * std::abs(k[0]) || k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 ||
      std::abs(k[8] - 1.0) > 1e-9)
    throw ParseError(path, FileLocation{},
                     "\"camera_matrix\": expected [fx 0 cx; 0 fy cy; 0 0 1] (skew is not supported)");
  BrownConradyDistortion distortion;
  if (const cv::FileNode d_node =
          FirstNode(fs, {"distortion_coefficients", "dist_coeffs", "distCoeffs", "D", "D1"});
      !d_node.empty()) {
    const auto d = ReadMatrixValues(d_node, path, "distortion_coefficients");
    if (d.size() != 4 && d.size() != 5 && d.size() != 8 && d.size() != 12 && d.size() != 14)
      throw ParseError(path, FileLocation{},
                       fmt::format("\"distortion_coefficients\": expected 4, 5, 8, 12 or 14 values "
                                   "(OpenCV order), got {}", d.size()));
    for (std::size_t i = 5; i < d.size(); ++i)
      if (d[i] != 0.0)
        throw ParseError(path, FileLocation{},
                         fmt::format("\"distortion_coefficients\": only the Brown-Conrady model "
                                     "(k1 k2 p1 p2 k3) is supported; coefficient {} is {}", i + 1, d[i]));
    distortion = {d[0], d[1], d[2], d[3], d.size() > 4 ? d[4] : 0.0};
  }
  auto integer = [&](std::initializer_list<const char*> keys, const char* name) {
    const cv::FileNode node = FirstNode(fs, keys);
    if (node.empty() || !node.isInt())
      throw ParseError(path, FileLocation{},
                       fmt::format("missing the image size (expected integer key \"{}\")", name));
    return static_cast<int>(node);
  };
  const int width = integer({"image_width", "width", "imageWidth"}, "image_width");
  const int height = integer({"image_height", "height", "imageHeight"}, "image_height");
  OpenCvCalibration result;
  try {
    result.camera = PinholeCamera(width, height, k[0], k[4], k[2], k[5], distortion);
  } catch (const InvalidArgument& e) {
    throw ParseError(path, FileLocation{}, e.what());
  }
  const cv::FileNode r_node = FirstNode(fs, {"R", "rotation"});
  const cv::FileNode t_node = FirstNode(fs, {"T", "translation"});
  if (!r_node.empty() && !t_node.empty()) {
    auto r = ReadMatrixValues(r_node, path, "R");
    const auto t = ReadMatrixValues(t_node, path, "T");
    if (r.size() == 3) {  // a Rodrigues vector
      cv::Mat rotation_matrix;
      cv::Rodrigues(cv::Mat(r), rotation_matrix);
      r.assign(rotation_matrix.begin<double>(), rotation_matrix.end<double>());
    }
    if (r.size() != 9 || t.size() != 3)
      throw ParseError(path, FileLocation{},
                       fmt::format("extrinsics: expected R 3x3 (or a 3-vector) and T 3x1, got {} and {} values",
                                   r.size(), t.size()));
    RigidTransform transform;
    for (int i = 0; i < 9; ++i) transform.rotation(i / 3, i % 3) = r[i];
    for (int i = 0; i < 3; ++i) transform.translation_m[i] = t[i] * translation_scale_to_m;
    try {
      transform.Validate("extrinsics R, T");
    } catch (const InvalidArgument& e) {
      throw ParseError(path, FileLocation{}, e.what());
    }
    result.extrinsics = transform;
  }
  return result;
}

}  // namespace kinemo::depth
