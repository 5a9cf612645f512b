// SPDX-License-Identifier: GPL-3.0-or-later
// The far end of a Bluetooth-framed stream for tests: a thread that reads framed telegrams
// from a descriptor and writes back the framed replies a script gives. It stops when the
// stream closes, when told to, or after a few seconds at most.
#pragma once

#include <atomic>
#include <thread>

#include "protocol/unique_fd.hpp"
#include "tests/support/scripted_link.hpp"

namespace nxtloop::testing {

class StreamPeer {
 public:
  StreamPeer(protocol::UniqueFd fd, ScriptedLink::Script script);
  ~StreamPeer();
  StreamPeer(const StreamPeer&) = delete;
  StreamPeer& operator=(const StreamPeer&) = delete;

  int requests() const { return requests_.load(); }

 private:
  void run();
  protocol::UniqueFd fd_;
  ScriptedLink::Script script_;
  std::atomic<bool> stop_{false};
  std::atomic<int> requests_{0};
  std::thread thread_;
};

// Writes all of bytes to fd (blocking), for tests that play the peer by hand.
void write_all(int fd, std::span<const std::uint8_t> bytes);
// Bluetooth-frames a telegram.
Bytes framed(std::span<const std::uint8_t> telegram);

}  // namespace nxtloop::testing
