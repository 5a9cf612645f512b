// SPDX-License-Identifier: GPL-3.0-or-later
// `nxtloop info --brick SPEC`: what the brick is, and whether a compass answers on port 1.
#pragma once

#include <cstdio>
#include <string>

#include "protocol/link.hpp"

namespace nxtloop::daemon {

struct InfoOptions {
  std::string brick = "emu";
  protocol::Milliseconds timeout{1000};
};

// Prints the report to out, or one line saying what went wrong to err. Returns the exit
// status: 0 on success, 1 when the brick cannot be reached or fails, 2 for a bad spec.
int run_info(const InfoOptions& options, std::FILE* out, std::FILE* err);

}  // namespace nxtloop::daemon
