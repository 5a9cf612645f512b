// SPDX-License-Identifier: GPL-3.0-or-later
// A serial device carrying the Bluetooth-framed stream: /dev/rfcommN (from `rfcomm bind`)
// or a pseudo-terminal such as nxtemu's. Put in raw mode with termios.
#pragma once

#include <memory>
#include <string_view>

#include "protocol/link.hpp"

namespace nxtloop::protocol {

Result<std::unique_ptr<Link>> open_serial(std::string_view path);

}  // namespace nxtloop::protocol
