// SPDX-License-Identifier: GPL-3.0-or-later
// Serves one emulated brick over a Bluetooth-framed byte stream in real time: a
// pseudo-terminal standing in for /dev/rfcommN, or TCP connections (one client at a time,
// as a brick takes one Bluetooth connection). Replies leave when the latency model says;
// the physics runs on between telegrams.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>

#include "protocol/clock.hpp"
#include "protocol/unique_fd.hpp"
#include "sim/brick_server.hpp"

namespace nxtloop::sim {

// A pseudo-terminal whose slave side a client opens as it would /dev/rfcomm0, reachable
// through a symlink that is removed again on destruction.
class PtyEndpoint {
 public:
  static Result<PtyEndpoint, std::string> create(const std::string& link_path);
  PtyEndpoint(PtyEndpoint&&) noexcept;
  PtyEndpoint& operator=(PtyEndpoint&&) = delete;
  ~PtyEndpoint();

  int master() const noexcept { return master_.get(); }
  const std::string& slave_path() const noexcept { return slave_path_; }
  const std::string& link_path() const noexcept { return link_path_; }

 private:
  PtyEndpoint() = default;
  protocol::UniqueFd master_;
  protocol::UniqueFd slave_;  // held open so that clients may come and go
  std::string slave_path_;
  std::string link_path_;
};

// A listening TCP socket; port 0 picks a free one.
class TcpEndpoint {
 public:
  static Result<TcpEndpoint, std::string> listen(const std::string& host, std::uint16_t port);
  int fd() const noexcept { return fd_.get(); }
  const std::string& address() const noexcept { return address_; }  // "127.0.0.1:9000"

 private:
  protocol::UniqueFd fd_;
  std::string address_;
};

// Serves one connected stream descriptor (a pty master, a socket, one end of a
// socketpair) until stop, the brick dropping the link, or the peer closing it.
std::string serve_stream(BrickServer& server, int fd, protocol::Clock& clock, const std::atomic<bool>& stop);

// Runs until stop becomes true or the brick drops the link (a fault, or it fell asleep).
// Returns a line saying why it ended.
std::string serve_pty(BrickServer& server, const PtyEndpoint& pty, protocol::Clock& clock,
                      const std::atomic<bool>& stop);
std::string serve_tcp(BrickServer& server, const TcpEndpoint& tcp, protocol::Clock& clock,
                      const std::atomic<bool>& stop);

}  // namespace nxtloop::sim
