#include "action_library.h"

#include <algorithm>
#include <system_error>

#include <fmt/format.h>

#include "kinemo/core/error.h"
#include "kinemo/eval/evaluate.h"
#include "kinemo/eval/evaluation_json.h"
#include "kinemo/eval/template.h"

namespace kinemo::server::internal {

namespace fs = std::filesystem;
using nlohmann::json;

ActionLibrary ActionLibrary::Load(const fs::path& dir) {
  std::error_code error;
  if (!fs::is_directory(dir, error))
    throw IoError(fmt::format("templates directory {}: not a directory", dir.string()));
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(dir, error))
    if (entry.is_regular_file() && entry.path().extension() == ".json") files.push_back(entry.path());
  if (error) throw IoError(fmt::format("templates directory {}: {}", dir.string(), error.message()));
  std::sort(files.begin(), files.end());
  ActionLibrary library;
  for (const auto& file : files) {
    auto loaded = std::make_shared<const eval::MotionTemplate>(eval::LoadTemplate(file));
    // The action id: the template's action (its spec id), by default the file name.
    std::string id = loaded->spec.id.empty() ? file.stem().string() : loaded->spec.id;
    if (library.templates_.count(id))
      throw InvalidArgument(fmt::format("templates {} and {} both define action '{}'",
                                        library.source_files_[id], file.string(), id));
    library.source_files_[id] = file.string();
    library.templates_.emplace(std::move(id), std::move(loaded));
  }
  return library;
}

std::vector<std::string> ActionLibrary::ids() const {
  std::vector<std::string> out;
  for (const auto& [id, t] : templates_) out.push_back(id);
  return out;
}

std::shared_ptr<const eval::MotionTemplate> ActionLibrary::Find(const std::string& id) const {
  const auto it = templates_.find(id);
  return it == templates_.end() ? nullptr : it->second;
}

json ActionLibrary::Describe(const std::string& id, bool with_curves) const {
  const auto t = Find(id);
  if (!t) return nullptr;
  const double rate = t->spec.rate_hz;
  json j = {{"id", id},
            {"name", t->spec.name},
            {"description", t->spec.description},
            {"angles", t->angles},
            {"frames", t->num_frames()},
            {"rate_hz", rate},
            {"duration_s", rate > 0 ? t->num_frames() / rate : 0.0},
            {"threshold", t->active_model().omega},
            {"personal", t->personal},
            {"recordings_used", t->recordings_used}};
  if (with_curves) {
    json curves = json::array();
    for (int a = 0; a < t->num_angles(); ++a) {
      std::vector<double> mean(t->num_frames()), band(t->num_frames());
      for (int f = 0; f < t->num_frames(); ++f) {
        mean[f] = t->mean_deg(f, a);
        band[f] = t->band_deg(f, a);
      }
      curves.push_back({{"name", t->angles[a]}, {"mean_deg", mean}, {"band_deg", band}});
    }
    j["curves"] = std::move(curves);
  }
  return j;
}

std::string ActionLibrary::Evaluate(const std::string& id, const Motion& motion,
                                   const std::string& source) const {
  const auto t = Find(id);
  if (!t) throw InvalidArgument(fmt::format("no action '{}'", id));
  const eval::Evaluation e = eval::Evaluate(*t, motion);
  return eval::EvaluationToJson(*t, e, {.file = source, .frames = motion.num_frames(), .report = ""});
}

}  // namespace kinemo::server::internal
