// SPDX-License-Identifier: GPL-3.0-or-later
// Turns a brick spec into a live link: the real links of protocol/, or an emulated brick.
#pragma once

#include <memory>
#include <string>

#include "protocol/brick_spec.hpp"
#include "protocol/link.hpp"
#include "protocol/open_link.hpp"

namespace nxtloop::daemon {

struct BrickConnection {
  std::unique_ptr<protocol::Link> link;
};

Result<BrickConnection> connect_brick(const protocol::BrickSpec& spec,
                                      const protocol::LinkOptions& options = {});

}  // namespace nxtloop::daemon
