// SPDX-License-Identifier: GPL-3.0-or-later
// An in-memory Link for tests: records every telegram sent and answers from a script, a
// function that maps a request to the replies the peer sends back (none for 0x80 commands,
// or to simulate a lost reply).
#pragma once

#include <deque>
#include <functional>
#include <string>
#include <vector>

#include "protocol/link.hpp"

namespace nxtloop::testing {

using Bytes = std::vector<std::uint8_t>;

class ScriptedLink final : public protocol::Link {
 public:
  using Script = std::function<std::vector<Bytes>(std::span<const std::uint8_t> request)>;

  explicit ScriptedLink(Script script, std::string name = "scripted");

  Result<void> send(std::span<const std::uint8_t> telegram, protocol::Milliseconds timeout) override;
  Result<std::size_t> receive(std::span<std::uint8_t> out, protocol::Milliseconds timeout) override;
  const std::string& name() const override { return name_; }

  // Queues a reply as if the peer had sent it unasked.
  void inject(Bytes reply) { replies_.push_back(std::move(reply)); }

  std::vector<Bytes> sent;

 private:
  Script script_;
  std::string name_;
  std::deque<Bytes> replies_;
};

}  // namespace nxtloop::testing
