// SPDX-License-Identifier: GPL-3.0-or-later
// An emulated brick joined to a link in memory: the client's side of the link hands each
// telegram to the brick server at the clock's time and receives each reply when it is due,
// sleeping on the clock until then. On a SimClock a whole conversation runs as fast as the
// host computes it, deterministically; on a SteadyClock it runs in real time.
//
// A link that carries program frames (a Bluetooth stream, as the "bt" latency model stands
// for) also delivers what the running program pushes unasked (the helper's frames): receive
// hands out replies and pushed telegrams in the order they arrive, advancing the brick as
// far as it must to find the frames written before its deadline.
#pragma once

#include <array>
#include <memory>
#include <optional>
#include <string>

#include "protocol/clock.hpp"
#include "protocol/link.hpp"
#include "sim/brick_server.hpp"

namespace nxtloop::sim {

class MemoryLink final : public protocol::Link {
 public:
  // carries_program_frames: the link is a Bluetooth stream with the client on it, so the
  // program's BluetoothWrite reaches the client (BrickServer::set_program_stream).
  MemoryLink(BrickServer& server, protocol::Clock& clock, std::string name = "emu",
             bool carries_program_frames = false);
  ~MemoryLink() override;
  MemoryLink(const MemoryLink&) = delete;
  MemoryLink& operator=(const MemoryLink&) = delete;

  Result<void> send(std::span<const std::uint8_t> telegram, protocol::Milliseconds timeout) override;
  Result<std::size_t> receive(std::span<std::uint8_t> out, protocol::Milliseconds timeout) override;
  const std::string& name() const override { return name_; }
  bool carries_program_frames() const override { return carries_frames_; }
  // Every wait is a sleep on the clock it was given.
  bool waits_cooperatively() const override { return true; }

 private:
  struct Pending {
    ReplyTelegram reply;
    protocol::Clock::time_point due{};
  };
  static constexpr std::size_t kCapacity = 32;
  Result<std::size_t> deliver_reply(std::span<std::uint8_t> out);
  Result<std::size_t> timed_out(protocol::Clock::time_point deadline);

  BrickServer& server_;
  protocol::Clock& clock_;
  std::string name_;
  bool carries_frames_;
  std::array<Pending, kCapacity> queue_{};
  std::size_t head_ = 0, count_ = 0;
  bool closed_ = false;
};

struct InProcessBrickOptions {
  RobotConfig robot;
  LinkLatency latency = LinkLatency::usb();
  FaultPlan faults;
  std::uint64_t seed = 1;
  // Whether the link carries the program's frames; unset: as the latency model says
  // (LinkLatency::stream: not over usb, where the brick cannot push).
  std::optional<bool> program_frames;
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
