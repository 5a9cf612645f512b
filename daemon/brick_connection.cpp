// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/brick_connection.hpp"

namespace nxtloop::daemon {

Result<BrickConnection> connect_brick(const protocol::BrickSpec& spec,
                                      const protocol::LinkOptions& options) {
  auto link = protocol::open_link(spec, options);
  if (!link) return link.error();
  return BrickConnection{std::move(*link)};
}

}  // namespace nxtloop::daemon
