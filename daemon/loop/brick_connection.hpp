// SPDX-License-Identifier: GPL-3.0-or-later
// Turns a brick spec into a live link: the real links of protocol/, or, for `emu`, an
// emulated brick in this process on the given clock.
#pragma once

#include <memory>

#include "protocol/brick_spec.hpp"
#include "protocol/clock.hpp"
#include "protocol/link.hpp"
#include "protocol/open_link.hpp"
#include "sim/memory_link.hpp"

namespace nxtloop::daemon {

struct BrickConnection {
  std::unique_ptr<sim::InProcessBrick> emulator;  // set for `emu`
  std::unique_ptr<protocol::Link> owned_link;     // set for the real links
  protocol::Link& link() { return emulator ? emulator->link() : *owned_link; }
};

Result<BrickConnection> connect_brick(const protocol::BrickSpec& spec, protocol::Clock& clock,
                                      const sim::InProcessBrickOptions& emulator = {},
                                      const protocol::LinkOptions& options = {});

}  // namespace nxtloop::daemon
