// SPDX-License-Identifier: GPL-3.0-or-later
// JSON from a client (an HTTP body, an MQTT payload), parsed only within bounds checked before
// the parse: at most kMaxJsonBytes, nested at most kMaxJsonDepth levels. nlohmann's parser
// does not recurse, but dumping and copying a value do: a 200 000-deep array sent as an MQTT
// command's "id" crashed the daemon when its reply echoed it (issue 24).
#pragma once

#include <nlohmann/json.hpp>

#include <cstddef>
#include <string>
#include <string_view>

#include "protocol/result.hpp"

namespace nxtloop::daemon {

inline constexpr std::size_t kMaxJsonBytes = 16 * 1024;  // the HTTP body limit, and MQTT's
inline constexpr std::size_t kMaxJsonDepth = 32;         // the API's deepest body is 3 ([[x, y]])

// How deep `text` nests arrays and objects (strings and their escapes skipped), or
// max_depth + 1 as soon as it is deeper; linear in the text, no allocation.
std::size_t json_depth(std::string_view text, std::size_t max_depth = kMaxJsonDepth);

// The value, or a one-line reason: "JSON over 16 KiB", "JSON nested over 32 levels", a
// syntax error ("the body must be a JSON object: " and nlohmann's message), or a number too
// large for a double ("numbers must be finite: ...").
Result<nlohmann::json, std::string> parse_bounded_json(std::string_view text, std::size_t max_bytes = kMaxJsonBytes,
                                                       std::size_t max_depth = kMaxJsonDepth);

// A command's "id", echoed in its reply only when it is a short scalar: a finite number, a
// boolean, or a string of at most kMaxEchoedIdBytes; anything else is not echoed.
inline constexpr std::size_t kMaxEchoedIdBytes = 64;
bool echoable_id(const nlohmann::json& id);

}  // namespace nxtloop::daemon
