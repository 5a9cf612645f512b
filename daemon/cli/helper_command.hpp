// SPDX-License-Identifier: GPL-3.0-or-later
// `nxtloop helper install|status|remove --brick SPEC`: the brick helper on a brick, for the
// people who look after the bricks (protocol/helper/CONTRACT.md).
#pragma once

#include <cstdio>
#include <string>

#include "protocol/link.hpp"

namespace nxtloop::daemon {

struct HelperOptions {
  std::string action;  // install, status, remove
  std::string brick;
  std::string helper_file;  // install: the .rxe (default: the one built with nxtloop)
  bool force = false;       // install: upload even when the brick has this version
  protocol::Milliseconds timeout{1000};
};

// Exit status: 0 done, 1 the brick failed or cannot be reached, 2 bad options or no file.
int run_helper(const HelperOptions& options, std::FILE* out, std::FILE* err);

}  // namespace nxtloop::daemon
