// SPDX-License-Identifier: GPL-3.0-or-later
// The emulated brick's direct-command server: takes telegrams from any endpoint (in
// memory, a pseudo-terminal, TCP, USB), answers exactly as the firmware does (reply
// lengths, status codes, nothing for 0x80 commands, malformed telegrams answered or
// dropped as a brick would), and says when each reply is due under the latency model and
// the fault plan. Nothing a client sends can crash or wedge it.
#pragma once

#include <cstdint>
#include <memory>
#include <random>
#include <span>

#include "sim/emulated_brick.hpp"
#include "sim/fault_plan.hpp"
#include "sim/link_latency.hpp"

namespace spdlog {
class logger;
}

namespace nxtloop::sim {

struct ServerOutcome {
  ReplyTelegram reply;                 // size 0: no reply
  EmulatedBrick::time_point due{};     // when the reply leaves the brick
  bool disconnect = false;             // the link drops now (fault, or the brick slept)
};

class BrickServer {
 public:
  using time_point = EmulatedBrick::time_point;

  BrickServer(EmulatedBrick& brick, LinkLatency latency = {}, FaultPlan faults = {},
              std::uint64_t seed = 1, std::string endpoint = "memory");

  // One telegram from the client, arrived at t.
  ServerOutcome handle(std::span<const std::uint8_t> telegram, time_point t);
  // Lets time pass with no telegram (physics, sleep timer, time-based faults).
  bool advance_to(time_point t);  // false once the link must drop

  EmulatedBrick& brick() noexcept { return brick_; }
  std::uint64_t telegrams() const noexcept { return telegrams_; }
  std::uint64_t replies() const noexcept { return replies_; }
  bool dropped() const noexcept { return dropped_; }
  // Why the link dropped: "the brick fell asleep", "fault: ...".
  const char* drop_reason() const noexcept { return drop_reason_; }

 private:
  EmulatedBrick& brick_;
  LinkLatency latency_;
  FaultPlan faults_;
  std::mt19937_64 rng_;
  std::string endpoint_;
  std::shared_ptr<spdlog::logger> log_;
  bool started_ = false;
  time_point start_{};
  time_point ready_at_{};  // the brick takes no command before this (Bluetooth turnaround)
  std::uint64_t telegrams_ = 0;
  std::uint64_t replies_ = 0;
  bool dropped_ = false;
  const char* drop_reason_ = "";
};

}  // namespace nxtloop::sim
