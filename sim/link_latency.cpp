// SPDX-License-Identifier: GPL-3.0-or-later
#include "sim/link_latency.hpp"

#include <fmt/format.h>

#include <charconv>

namespace nxtloop::sim {
namespace {
bool parse_ms(std::string_view s, double& out) {
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc{} && end == s.data() + s.size() && out >= 0 && out <= 10000;
}
}  // namespace

Result<LinkLatency, std::string> parse_link_latency(std::string_view text) {
  if (text == "none") return LinkLatency::none();
  if (text == "usb") return LinkLatency::usb();
  if (text == "bt") return LinkLatency::bluetooth();
  const auto colon = text.find(':');
  LinkLatency l{std::string{text}, 0, 0, 0, 0, true};
  if (!parse_ms(text.substr(0, colon), l.reply_min_ms) ||
      (colon != std::string_view::npos && !parse_ms(text.substr(colon + 1), l.gap_after_reply_ms))) {
    return fmt::format("bad latency '{}': expected none, usb, bt, or REPLY_MS[:GAP_MS] (e.g. 5:30)", text);
  }
  l.reply_max_ms = l.reply_min_ms;
  return l;
}

}  // namespace nxtloop::sim
