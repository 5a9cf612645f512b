// SPDX-License-Identifier: GPL-3.0-or-later
// Opens the link a brick spec names. `emu` is not a link of this layer: the caller that
// owns an emulator (sim/, daemon/) creates it.
#pragma once

#include <memory>

#include "protocol/brick_spec.hpp"
#include "protocol/link.hpp"

namespace nxtloop::protocol {

struct LinkOptions {
  Milliseconds connect_timeout{5000};
};

Result<std::unique_ptr<Link>> open_link(const BrickSpec& spec, const LinkOptions& options = {});

}  // namespace nxtloop::protocol
