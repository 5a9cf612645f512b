// SPDX-License-Identifier: GPL-3.0-or-later
// A non-blocking connect bounded by a timeout, shared by the RFCOMM and TCP links; and a
// listening TCP socket, shared by the emulator's endpoint and the classroom service.
#pragma once

#include <sys/socket.h>

#include <cstdint>
#include <string>

#include "protocol/link.hpp"
#include "protocol/unique_fd.hpp"

namespace nxtloop::protocol {

Result<void> connect_with_timeout(const UniqueFd& fd, const sockaddr* address, socklen_t size,
                                  Milliseconds timeout);

// A non-blocking listening socket on HOST:PORT (port 0: a free one; an empty host: every
// address), SO_REUSEADDR, on the first address that binds. Its bound address and port.
struct ListeningSocket {
  UniqueFd fd;
  sockaddr_storage address{};
  std::uint16_t port = 0;
};
Result<ListeningSocket, std::string> listen_tcp(const std::string& host, std::uint16_t port, int backlog);

}  // namespace nxtloop::protocol
