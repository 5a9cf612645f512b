// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/cli/adapters_command.hpp"

#include <fmt/format.h>

#include <map>
#include <vector>

#include "daemon/service/classroom_config.hpp"
#include "protocol/brick_spec.hpp"

namespace nxtloop::daemon {

int run_adapters(const AdaptersOptions& o, std::FILE* out, std::FILE* err, protocol::BluetoothSystem& system) {
  // The configuration's Bluetooth robots, by adapter (no name: the default, counted as hci0).
  std::map<std::string, std::vector<std::string>> robots;
  if (!o.config.empty()) {
    auto cfg = load_classroom_config(o.config);
    if (!cfg) {
      fmt::print(err, "nxtloop adapters: {}\n", cfg.error());
      return 2;
    }
    for (const auto& r : cfg->robots) {
      auto spec = protocol::parse_brick_spec(r.brick);
      if (!spec) continue;
      if (const auto* bt = std::get_if<protocol::BluetoothSpec>(&*spec)) {
        robots[bt->adapter.empty() ? "hci0" : bt->adapter].push_back(r.name);
      }
    }
  }
  auto used = [&](const std::string& key) {
    const auto it = robots.find(key);
    if (it == robots.end()) return std::string{};
    std::string names;
    for (const auto& n : it->second) names += (names.empty() ? "" : ", ") + n;
    return fmt::format("  {} of {} robots: {}", it->second.size(), protocol::kMaxConnectionsPerAdapter, names);
  };
  auto list = protocol::list_bluetooth_adapters(system);
  if (!list) {
    fmt::print(err, "nxtloop adapters: {}\n", list.error().message());
    for (const auto& [adapter, names] : robots) fmt::print(out, "{:<18}  (not checked){}\n", adapter, used(adapter));
    return 1;
  }
  if (list->empty()) fmt::print(out, "no Bluetooth adapters: is a dongle plugged in? (bluetoothctl list)\n");
  for (const auto& a : *list) {
    std::string line = fmt::format("{:<6}  {}  {}", a.name, a.address, a.up ? "up  " : "down");
    line += used(a.name);
    if (a.address != a.name) line += used(a.address);
    fmt::print(out, "{}\n", line);
  }
  // Robots on adapters this machine does not have.
  for (const auto& [adapter, names] : robots) {
    bool found = false;
    for (const auto& a : *list) found = found || a.name == adapter || a.address == adapter;
    if (!found) fmt::print(out, "{:<18}  not on this machine{}\n", adapter, used(adapter));
  }
  return 0;
}

}  // namespace nxtloop::daemon
