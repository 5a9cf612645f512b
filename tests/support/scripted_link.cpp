// SPDX-License-Identifier: GPL-3.0-or-later
#include "tests/support/scripted_link.hpp"

#include <algorithm>

namespace nxtloop::testing {

ScriptedLink::ScriptedLink(Script script, std::string name)
    : script_(std::move(script)), name_(std::move(name)) {}

Result<void> ScriptedLink::send(std::span<const std::uint8_t> telegram, protocol::Milliseconds) {
  sent.emplace_back(telegram.begin(), telegram.end());
  for (auto& reply : script_(telegram)) replies_.push_back(std::move(reply));
  return {};
}

Result<std::size_t> ScriptedLink::receive(std::span<std::uint8_t> out, protocol::Milliseconds) {
  if (replies_.empty()) return protocol::make_error(protocol::Errc::Timeout, "no reply in time");
  Bytes reply = std::move(replies_.front());
  replies_.pop_front();
  const auto n = std::min(reply.size(), out.size());
  std::copy_n(reply.begin(), n, out.begin());
  return n;
}

}  // namespace nxtloop::testing
