// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/loop/brick_connection.hpp"

namespace nxtloop::daemon {

Result<BrickConnection> connect_brick(const protocol::BrickSpec& spec, protocol::Clock& clock,
                                      const sim::InProcessBrickOptions& emulator,
                                      const protocol::LinkOptions& options) {
  BrickConnection c;
  if (std::holds_alternative<protocol::EmulatorSpec>(spec)) {
    c.emulator = std::make_unique<sim::InProcessBrick>(emulator, clock);
    return c;
  }
  auto link = protocol::open_link(spec, options);
  if (!link) return link.error();
  c.owned_link = std::move(*link);
  return c;
}

}  // namespace nxtloop::daemon
