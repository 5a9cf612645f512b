// SPDX-License-Identifier: GPL-3.0-or-later
// The project's plotting scripts (scripts/*.py, python3-matplotlib), found at run time.
#pragma once

#include <string>
#include <vector>

namespace nxtloop::daemon {

// $NXTLOOP_SCRIPTS, else the installed location, else the source tree's scripts/.
std::string scripts_dir();
// $NXTLOOP_PYTHON, else Debian's /usr/bin/python3 (which has python3-matplotlib).
std::string python();
// Runs scripts_dir()/name with the arguments; returns its exit status (-1 if it died).
int run_script(const std::string& name, const std::vector<std::string>& args);

}  // namespace nxtloop::daemon
