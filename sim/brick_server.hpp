// SPDX-License-Identifier: GPL-3.0-or-later
// The emulated brick's direct-command server: takes telegrams from any endpoint (in
// memory, a pseudo-terminal, TCP, USB), answers exactly as the firmware does (reply
// lengths, status codes, nothing for 0x80 commands, malformed telegrams answered or
// dropped as a brick would), and says when each reply is due under the latency model and
// the fault plan. Nothing a client sends can crash or wedge it.
//
// It also carries what the running program sends unasked (the helper's frames, written
// with BluetoothWrite): when the endpoint is a Bluetooth stream (set_program_stream), each
// telegram the program writes is queued with the time it reaches the host, in order, and
// the endpoint takes it from next_push/take_push when that time comes.
#pragma once

#include <array>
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

// A telegram the running program sent the host unasked, and when it arrives there.
struct PushedTelegram {
  ReplyTelegram telegram;
  EmulatedBrick::time_point due{};      // when it reaches the host
};

class BrickServer final : private ProgramStream {
 public:
  using time_point = EmulatedBrick::time_point;
  static constexpr std::size_t kPushCapacity = 256;  // unread pushes kept; older ones are dropped

  BrickServer(EmulatedBrick& brick, LinkLatency latency = {}, FaultPlan faults = {},
              std::uint64_t seed = 1, std::string endpoint = "memory");
  ~BrickServer() override;
  BrickServer(const BrickServer&) = delete;
  BrickServer& operator=(const BrickServer&) = delete;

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
  const LinkLatency& latency() const noexcept { return latency_; }

  // ---- what the running program pushes (Bluetooth streams only) ----
  // Whether this endpoint carries the program's output: a Bluetooth stream with a host on
  // it. Off (the default, and always on USB), the program's BluetoothWrite fails.
  void set_program_stream(bool carried) noexcept;
  bool program_stream() const noexcept { return program_stream_; }
  // Whether the link drops when a program that wrote to the stream ends, as the firmware
  // closes the stream then (EmulatedBrick::take_stream_closed). On by default; nxtemu's pty
  // and TCP endpoints turn it off (sim/README.md, deviations).
  void set_close_stream_on_program_end(bool on) noexcept { close_stream_on_program_end_ = on; }
  // The oldest pushed telegram not taken yet, among those the program wrote up to the
  // brick's time (advance_to finds more); nullptr when there is none.
  const PushedTelegram* next_push() const noexcept {
    return push_count_ == 0 ? nullptr : &pushes_[push_head_];
  }
  // Takes the oldest one out; false when there is none.
  bool take_push(PushedTelegram& out) noexcept;
  // No telegram the program has not written yet can arrive before this: the brick's time
  // plus the least latency.
  time_point push_horizon() const noexcept;

 private:
  void program_output(std::span<const std::uint8_t> telegram, time_point written) override;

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
  bool program_stream_ = false;
  bool close_stream_on_program_end_ = true;
  std::array<PushedTelegram, kPushCapacity> pushes_{};
  std::size_t push_head_ = 0, push_count_ = 0;
  time_point last_push_due_{};
};

}  // namespace nxtloop::sim
