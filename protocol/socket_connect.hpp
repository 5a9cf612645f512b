// SPDX-License-Identifier: GPL-3.0-or-later
// A non-blocking connect bounded by a timeout, shared by the RFCOMM and TCP links.
#pragma once

#include <sys/socket.h>

#include "protocol/link.hpp"
#include "protocol/unique_fd.hpp"

namespace nxtloop::protocol {

Result<void> connect_with_timeout(const UniqueFd& fd, const sockaddr* address, socklen_t size,
                                  Milliseconds timeout);

}  // namespace nxtloop::protocol
