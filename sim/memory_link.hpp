// SPDX-License-Identifier: GPL-3.0-or-later
// An emulated brick joined to a link in memory: the client's side of the link hands each
// telegram to the brick server at the clock's time and receives each reply when it is due,
// sleeping on the clock until then. On a SimClock a whole conversation runs as fast as the
// host computes it, deterministically; on a SteadyClock it runs in real time.
#pragma once

#include <array>
#include <memory>
#include <string>

#include "protocol/clock.hpp"
#include "protocol/link.hpp"
#include "sim/brick_server.hpp"

namespace nxtloop::sim {

class MemoryLink final : public protocol::Link {
 public:
  MemoryLink(BrickServer& server, protocol::Clock& clock, std::string name = "emu");

  Result<void> send(std::span<const std::uint8_t> telegram, protocol::Milliseconds timeout) override;
  Result<std::size_t> receive(std::span<std::uint8_t> out, protocol::Milliseconds timeout) override;
  const std::string& name() const override { return name_; }

 private:
  struct Pending {
    ReplyTelegram reply;
    protocol::Clock::time_point due{};
  };
  static constexpr std::size_t kCapacity = 32;
  BrickServer& server_;
  protocol::Clock& clock_;
  std::string name_;
  std::array<Pending, kCapacity> queue_{};
  std::size_t head_ = 0, count_ = 0;
  bool closed_ = false;
};

struct InProcessBrickOptions {
  RobotConfig robot;
  LinkLatency latency = LinkLatency::usb();
  FaultPlan faults;
  std::uint64_t seed = 1;
};

// An emulated brick, its server and an in-memory link to it, on the given clock.
class InProcessBrick {
 public:
  InProcessBrick(InProcessBrickOptions options, protocol::Clock& clock);
  protocol::Link& link() noexcept { return link_; }
  EmulatedBrick& brick() noexcept { return brick_; }
  BrickServer& server() noexcept { return server_; }

 private:
  EmulatedBrick brick_;
  BrickServer server_;
  MemoryLink link_;
};

}  // namespace nxtloop::sim
