// SPDX-License-Identifier: GPL-3.0-or-later
// The Bluetooth-framed stream over TCP: the emulator's network endpoint.
#pragma once

#include <cstdint>
#include <memory>
#include <string_view>

#include "protocol/link.hpp"

namespace nxtloop::protocol {

Result<std::unique_ptr<Link>> open_tcp(std::string_view host, std::uint16_t port,
                                       Milliseconds connect_timeout);

}  // namespace nxtloop::protocol
