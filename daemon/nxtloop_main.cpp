// SPDX-License-Identifier: GPL-3.0-or-later
// nxtloop: one robot from the command line.
#include <CLI/CLI.hpp>

#include <cstdio>

#include "daemon/info_command.hpp"
#include "protocol/brick_spec.hpp"
#include "protocol/logging.hpp"

int main(int argc, char** argv) {
  using namespace nxtloop;
  CLI::App app{"nxtloop: real-time fuzzy control of LEGO MINDSTORMS NXT robots from a PC"};
  app.set_version_flag("--version", std::string{NXTLOOP_VERSION});
  app.require_subcommand(1);
  std::string log_level = "warn";
  app.add_option("--log-level", log_level,
                 "trace, debug (every telegram in hex), info, warn, error or off")
      ->capture_default_str();

  daemon::InfoOptions info;
  int timeout_ms = static_cast<int>(info.timeout.count());
  auto* info_cmd = app.add_subcommand(
      "info", "Show the brick's name, address, versions, battery, free flash and compass");
  info_cmd->add_option("--brick", info.brick, std::string{"The brick: "} + std::string{protocol::kBrickSpecForms})
      ->capture_default_str();
  info_cmd->add_option("--timeout", timeout_ms, "Milliseconds to wait for each reply")
      ->check(CLI::Range(1, 60000))
      ->capture_default_str();
  // Every subcommand takes --log-level too, wherever it is written.
  info_cmd->add_option("--log-level", log_level, "As the global --log-level");

  CLI11_PARSE(app, argc, argv);

  const auto level = logging::parse_level(log_level);
  if (!level) {
    std::fprintf(stderr, "nxtloop: --log-level %s: expected trace, debug, info, warn, error or off\n",
                 log_level.c_str());
    return 2;
  }
  logging::set_level(*level);

  if (*info_cmd) {
    info.timeout = protocol::Milliseconds{timeout_ms};
    return daemon::run_info(info, stdout, stderr);
  }
  return 2;
}
