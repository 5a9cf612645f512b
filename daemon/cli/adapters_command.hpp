// SPDX-License-Identifier: GPL-3.0-or-later
// `nxtloop adapters [--config FILE]`: the machine's Bluetooth adapters (the kernel's HCI
// device list) with their addresses, and, with nxtloopd's configuration, which of its robots
// use each (at most 7 an adapter: one piconet).
#pragma once

#include <cstdio>
#include <string>

#include "protocol/rfcomm_link.hpp"

namespace nxtloop::daemon {

struct AdaptersOptions {
  std::string config;  // nxtloopd's configuration, optional
};

// Exit status: 0 listed; 1 the adapters could not be listed (no Bluetooth: the robots per
// adapter are still shown, from the configuration); 2 a bad configuration.
int run_adapters(const AdaptersOptions& options, std::FILE* out, std::FILE* err,
                 protocol::BluetoothSystem& system = protocol::kernel_bluetooth());

}  // namespace nxtloop::daemon
