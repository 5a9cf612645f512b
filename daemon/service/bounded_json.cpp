// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/service/bounded_json.hpp"

#include <fmt/format.h>

#include <cmath>

namespace nxtloop::daemon {

std::size_t json_depth(std::string_view text, std::size_t max_depth) {
  std::size_t depth = 0, deepest = 0;
  bool in_string = false, escaped = false;
  for (const char c : text) {
    if (in_string) {
      if (escaped) {
        escaped = false;
      } else if (c == '\\') {
        escaped = true;
      } else if (c == '"') {
        in_string = false;
      }
      continue;
    }
    if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > deepest) deepest = depth;
      if (deepest > max_depth) return max_depth + 1;
    } else if ((c == ']' || c == '}') && depth > 0) {
      --depth;
    }
  }
  return deepest;
}

Result<nlohmann::json, std::string> parse_bounded_json(std::string_view text, std::size_t max_bytes,
                                                       std::size_t max_depth) {
  if (text.size() > max_bytes) return fmt::format("JSON over {} KiB", max_bytes / 1024);
  if (json_depth(text, max_depth) > max_depth) return fmt::format("JSON nested over {} levels", max_depth);
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    // nlohmann's message after its "[json.exception.KIND.N] " tag: a syntax error (parse_error),
    // or a number too large for a double, "number overflow parsing '1e309'" (out_of_range).
    std::string why = e.what();
    if (const auto tag = why.find("] "); tag != std::string::npos) why.erase(0, tag + 2);
    const bool overflow = dynamic_cast<const nlohmann::json::out_of_range*>(&e) != nullptr;
    return (overflow ? "numbers must be finite: " : "the body must be a JSON object: ") + why;
  }
}

bool echoable_id(const nlohmann::json& id) {
  if (id.is_boolean()) return true;
  if (id.is_number()) return std::isfinite(id.get<double>());
  if (id.is_string()) return id.get_ref<const std::string&>().size() <= kMaxEchoedIdBytes;
  return false;
}

}  // namespace nxtloop::daemon
