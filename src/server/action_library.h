// The exercise templates a server offers, loaded once at start and shared read-only by
// every session. Internal to the server module; the eval module owns the template format.
#pragma once

#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "kinemo/core/motion.h"

namespace kinemo::eval {
struct MotionTemplate;
}

namespace kinemo::server::internal {

class ActionLibrary {
 public:
  ActionLibrary() = default;
  // Loads every *.json in `dir` as an eval template; the template's `action` field is
  // its id. Throws kinemo::Error naming the file when one is unreadable, and
  // InvalidArgument when two templates share an action id.
  static ActionLibrary Load(const std::filesystem::path& dir);

  std::vector<std::string> ids() const;
  int size() const { return static_cast<int>(templates_.size()); }
  // nullptr when unknown.
  std::shared_ptr<const eval::MotionTemplate> Find(const std::string& id) const;

  // {"id", "description", "angles", "frames", "rate_hz", "threshold", ...}; with
  // `with_curves` also the template's mean angle curves and tolerance band per frame
  // (for plotting live angles against them).
  nlohmann::json Describe(const std::string& id, bool with_curves) const;

  // The JSON text `kinemo eval --json` prints for a whole recording against template
  // `id` (eval::EvaluationToJson), compact; `source` is its "file" value.
  std::string Evaluate(const std::string& id, const Motion& motion,
                       const std::string& source) const;

 private:
  std::map<std::string, std::shared_ptr<const eval::MotionTemplate>> templates_;
  std::map<std::string, std::string> source_files_;
};

}  // namespace kinemo::server::internal
