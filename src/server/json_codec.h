// The wire format of the REST API and the push channel (docs/API.md): request parsing
// with strict validation, and JSON encoding of stream results. Internal to the server.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "kinemo/core/error.h"
#include "kinemo/core/layout.h"
#include "kinemo/stream/session.h"

namespace kinemo::server::internal {

// A request the server refuses: HTTP status (4xx), a stable machine-readable code and a
// message saying what was expected.
class HttpError : public Error {
 public:
  HttpError(int status, std::string code, const std::string& message)
      : Error(message), status_(status), code_(std::move(code)) {}
  int status() const { return status_; }
  const std::string& code() const { return code_; }

 private:
  int status_;
  std::string code_;
};

// {"error": {"code": code, "message": message, "status": status}}
nlohmann::json ErrorBody(int status, std::string_view code, std::string_view message);

// Deepest JSON nesting accepted. The frames body needs 4 levels; 32 leaves room for
// clients' extra fields and rejects "[[[[...]]]]" bombs before they reach the parser.
inline constexpr int kMaxJsonDepth = 32;

// HttpError 400 "too_deep" when `text` nests deeper than kMaxJsonDepth.
void CheckJsonDepth(std::string_view text);

// Parses a request body as a JSON object; HttpError 400 "malformed_json" with the byte
// offset on syntax errors, "too_deep" beyond kMaxJsonDepth, "expected_object" otherwise.
nlohmann::json ParseJsonObject(std::string_view body);

// A required string field of `object`; HttpError 400 "missing_field" / "wrong_type".
std::string RequiredString(const nlohmann::json& object, const char* key);

// Frames of a POST .../frames body: {"frames": [{"t": s, "joints": [[x, y, z, c], ...]}]}.
// Each joint is [x, y, z] (confidence 1), [x, y, z, c] or null (missing); c = 0 means
// missing. HttpError 400 naming the frame and joint for every violation, 413
// "too_many_frames" beyond `max_frames`, 422 "wrong_layout" when a frame's joint count is
// not the session layout's.
std::vector<stream::FrameInput> ParseFrames(const nlohmann::json& body,
                                            const SkeletonLayout& layout, int max_frames);

nlohmann::json ToJson(const stream::RepetitionResult& repetition);
nlohmann::json ToJson(const stream::Event& event);
nlohmann::json ToJson(const stream::FrameResult& result);
nlohmann::json ToJson(const stream::SessionSummary& summary);

}  // namespace kinemo::server::internal
