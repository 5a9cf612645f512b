// SPDX-License-Identifier: GPL-3.0-or-later
// nxtloop: one robot, and the controller, from the command line.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <iostream>

#include "daemon/fuzzy_commands.hpp"
#include "daemon/info_command.hpp"
#include "protocol/brick_spec.hpp"
#include "protocol/logging.hpp"

namespace {

struct ControllerOptions {
  nxtloop::control::FuzzyPdParams params;
  double H = 0;  // 0: H = L
  std::string method = "closed";
};

// The fuzzy PD's parameters, on every subcommand that takes a controller.
void add_controller_options(CLI::App* cmd, ControllerOptions& o) {
  cmd->add_option("--L", o.params.L, "Half-width of the input universe")->required();
  cmd->add_option("--ge", o.params.Ge, "Error gain Ge")->required();
  cmd->add_option("--gr", o.params.Gr, "Rate gain Gr")->required();
  cmd->add_option("--gu", o.params.Gu, "Output gain Gu")->required();
  cmd->add_option("--H", o.H, "Output singleton magnitude (default: L)");
  cmd->add_option("--method", o.method, "closed (the 20-region closed form) or rules (the four rules)")
      ->check(CLI::IsMember({"closed", "rules"}))
      ->capture_default_str();
}

nxtloop::control::FuzzyPdParams resolved(const ControllerOptions& o) {
  auto p = o.params;
  p.H = o.H > 0 ? o.H : p.L;
  return p;
}

nxtloop::control::FuzzyPdMethod method(const ControllerOptions& o) {
  return o.method == "rules" ? nxtloop::control::FuzzyPdMethod::Rules : nxtloop::control::FuzzyPdMethod::ClosedForm;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace nxtloop;
  CLI::App app{"nxtloop: real-time fuzzy control of LEGO MINDSTORMS NXT robots from a PC"};
  app.set_version_flag("--version", std::string{NXTLOOP_VERSION});
  app.require_subcommand(1);
  std::string log_level = "warn";
  const std::string log_help = "trace, debug (every telegram in hex), info, warn, error or off";
  app.add_option("--log-level", log_level, log_help)->capture_default_str();

  daemon::InfoOptions info;
  int timeout_ms = static_cast<int>(info.timeout.count());
  auto* info_cmd = app.add_subcommand(
      "info", "Show the brick's name, address, versions, battery, free flash and compass");
  info_cmd->add_option("--brick", info.brick, std::string{"The brick: "} + std::string{protocol::kBrickSpecForms})
      ->capture_default_str();
  info_cmd->add_option("--timeout", timeout_ms, "Milliseconds to wait for each reply")
      ->check(CLI::Range(1, 60000))
      ->capture_default_str();

  ControllerOptions fuzzy;
  auto* fuzzy_cmd = app.add_subcommand(
      "fuzzy", "Read lines \"e r\" (raw error and rate) on standard input, print u* = Gu * FPD(Ge e, Gr r) for each");
  add_controller_options(fuzzy_cmd, fuzzy);

  ControllerOptions surface;
  daemon::SurfaceOptions surface_opts;
  auto* surface_cmd = app.add_subcommand("surface", "Write the control surface on a grid (CSV), and plot it");
  add_controller_options(surface_cmd, surface);
  surface_cmd->add_option("--out", surface_opts.csv, "The CSV file (e, r, E, R, u)")->required();
  surface_cmd->add_option("--plot", surface_opts.plot, "A PNG of the surface and its regions");
  surface_cmd->add_option("--points", surface_opts.points, "Grid points per axis")->capture_default_str();

  ControllerOptions exported;
  std::string format, export_out;
  auto* export_cmd = app.add_subcommand("export", "Write the controller for fuzzylite (FLL) or MATLAB (.fis)");
  add_controller_options(export_cmd, exported);
  export_cmd->add_option("--format", format, "fll or fis")->required()->check(CLI::IsMember({"fll", "fis"}));
  export_cmd->add_option("--out", export_out, "The file (default: standard output)");

  // Every subcommand takes --log-level too, wherever it is written.
  for (auto* cmd : {info_cmd, fuzzy_cmd, surface_cmd, export_cmd}) {
    cmd->add_option("--log-level", log_level, log_help);
  }

  CLI11_PARSE(app, argc, argv);

  const auto level = logging::parse_level(log_level);
  if (!level) {
    std::fprintf(stderr, "nxtloop: --log-level %s: expected %s\n", log_level.c_str(), log_help.c_str());
    return 2;
  }
  logging::set_level(*level);

  if (*info_cmd) {
    info.timeout = protocol::Milliseconds{timeout_ms};
    return daemon::run_info(info, stdout, stderr);
  }
  if (*fuzzy_cmd) return daemon::run_fuzzy(resolved(fuzzy), method(fuzzy), std::cin, stdout, stderr);
  if (*surface_cmd) return daemon::run_surface(resolved(surface), method(surface), surface_opts, stdout, stderr);
  if (*export_cmd) return daemon::run_export(resolved(exported), format, export_out, stdout, stderr);
  return 2;
}
