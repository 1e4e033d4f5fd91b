#include <nlohmann/json.hpp>
#include <fmt/format.h>

#include "kinemo/core/error.h"
#include "kinemo/io/motion_io.h"
#include "kinemo/io/text.h"
#include "io_internal.h"

namespace kinemo::io {

LayoutPtr ParseLayoutJson(const std::string& json_text, const std::string& source_name) {
  nlohmann::json j = internal::ParseJsonOrThrow(json_text, source_name);
  auto fail = [&](const std::string& what) { throw ParseError(source_name, {}, what); };
  if (!j.is_object()) fail("expected a JSON object {\"id\", \"joints\", \"parents\"}");
  if (!j.contains("id") || !j["id"].is_string()) fail("\"id\" must be a string");
  if (!j.contains("joints") || !j["joints"].is_array()) fail("\"joints\" must be an array of names");
  if (!j.contains("parents") || !j["parents"].is_array())
    fail("\"parents\" must be an array of parent indices (-1 for the root)");
  std::vector<std::string> names;
  for (const auto& n : j["joints"]) {
    if (!n.is_string()) fail("\"joints\" must contain only strings");
    names.push_back(n.get<std::string>());
  }
  std::vector<int> parents;
  for (const auto& p : j["parents"]) {
    if (!p.is_number_integer()) fail("\"parents\" must contain only integers");
    const auto v = p.get<std::int64_t>();
    if (v < -1 || v >= static_cast<std::int64_t>(names.size()))
      fail(fmt::format("parent index {} out of range [-1, {})", v, names.size()));
    parents.push_back(static_cast<int>(v));
  }
  std::vector<Eigen::Vector3d> offsets;
  if (j.contains("rest_offsets_m")) {
    const auto& o = j["rest_offsets_m"];
    if (!o.is_array()) fail("\"rest_offsets_m\" must be an array of [x, y, z]");
    for (const auto& v : o) {
      if (!v.is_array() || v.size() != 3 || !v[0].is_number() || !v[1].is_number() ||
          !v[2].is_number())
        fail("\"rest_offsets_m\" entries must be [x, y, z] numbers");
      offsets.emplace_back(v[0].get<double>(), v[1].get<double>(), v[2].get<double>());
      if (!offsets.back().allFinite()) fail("\"rest_offsets_m\" must be finite");
    }
  }
  std::optional<std::array<CoreJointSource, kNumCoreJoints>> core;
  if (j.contains("core")) {
    if (!j["core"].is_object()) fail("\"core\" must map core joint names to joint names");
    core = GuessCoreMapping(names);
    auto index_of = [&](const nlohmann::json& name) {
      if (!name.is_string()) fail("\"core\" values must be joint names");
      for (int i = 0; i < static_cast<int>(names.size()); ++i)
        if (names[i] == name.get<std::string>()) return i;
      fail(fmt::format("\"core\" names unknown joint '{}'", name.get<std::string>()));
      return -1;
    };
    for (const auto& [key, value] : j["core"].items()) {
      const auto cj = CoreJointFromString(key);
      if (!cj) fail(fmt::format("\"core\" has unknown core joint '{}'", key));
      CoreJointSource s;
      if (value.is_array() && value.size() == 2) {
        s.joint_a = index_of(value[0]);
        s.joint_b = index_of(value[1]);
      } else {
        s.joint_a = index_of(value);
      }
      (*core)[static_cast<int>(*cj)] = s;
    }
  }
  try {
    return std::make_shared<const SkeletonLayout>(j["id"].get<std::string>(), std::move(names),
                                                  std::move(parents), core, std::move(offsets));
  } catch (const InvalidArgument& e) {
    throw ParseError(source_name, {}, e.what());
  }
}

LayoutPtr LoadLayoutFile(const std::filesystem::path& path) {
  return ParseLayoutJson(ReadFileBytes(path), path.string());
}

}  // namespace kinemo::io
