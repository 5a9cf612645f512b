// SPDX-License-Identifier: GPL-3.0-or-later
// nxtloop: one robot, and the controller, from the command line.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <iostream>

#include <csignal>
#include <sstream>

#include "daemon/fuzzy_commands.hpp"
#include "daemon/run_command.hpp"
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

std::atomic<int> g_stop_signal{0};
void on_signal(int sig) { g_stop_signal = sig; }

// "GE,GR,GU".
bool parse_gains(const std::string& text, nxtloop::control::FuzzyPdParams& p) {
  std::istringstream in{text};
  char c1 = 0, c2 = 0;
  double ge = 0, gr = 0, gu = 0;
  if (!(in >> ge >> c1 >> gr >> c2 >> gu) || c1 != ',' || c2 != ',' || !in.eof()) return false;
  p.Ge = ge, p.Gr = gr, p.Gu = gu;
  return true;
}

struct RunCli {
  nxtloop::daemon::RunOptions options;
  std::uint64_t iterations = 0;
  double duration = 0;
  std::string gains;
  double L = 0;
  std::string waypoints = "1,1";
  std::string heading_source = "odometry";
  bool no_progress = false;
};

void add_run_options(CLI::App* cmd, RunCli& r, const std::string& default_gains) {
  auto& o = r.options;
  cmd->add_option("--iterations", r.iterations, "Number of cycles");
  cmd->add_option("--duration", r.duration, "Seconds to run (of the run's clock)");
  cmd->add_option("--rate", o.experiment.rate_hz, "Cycles a second")->capture_default_str();
  cmd->add_option("--brick", o.brick, std::string{"The brick: "} + std::string{nxtloop::protocol::kBrickSpecForms})
      ->capture_default_str();
  cmd->add_option("--gains", r.gains, "GE,GR,GU (default " + default_gains + ", the paper's)");
  cmd->add_option("--L", r.L, "Half-width of the fuzzy universe (default 360); H = L");
  cmd->add_option("--csv", o.csv, "Write every cycle to this CSV file");
  cmd->add_option("--plot", o.plot, "Draw the paper's figure to this PNG (needs --csv)");
  cmd->add_option("--clock", o.clock, "sim (default for emu) or real (always for a real brick)")
      ->check(CLI::IsMember({"sim", "real"}));
  cmd->add_option("--timeout", o.timeout_ms, "Milliseconds to wait for each reply")->capture_default_str();
  cmd->add_option("--emu-latency", o.emu_latency, "emu only: none, usb, bt or REPLY_MS[:GAP_MS]")->capture_default_str();
  cmd->add_option("--emu-heading", o.emu_heading_deg, "emu only: the compass heading at the start")
      ->capture_default_str();
  cmd->add_option("--robot", o.robot_file, "emu only: a robot file (TOML)");
  cmd->add_option("--seed", o.seed, "emu only: seed of the noise and latency")->capture_default_str();
  cmd->add_flag("--no-progress", r.no_progress, "No live progress line");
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

  auto* run_cmd = app.add_subcommand("run", "Run one experiment of the paper on one robot");
  run_cmd->require_subcommand(1);
  RunCli orient, path;
  auto* orient_cmd = run_cmd->add_subcommand(
      "orientation", "Turn in place to a compass heading (the paper's figure 9: nxtloop run orientation --target 90)");
  orient_cmd->add_option("--target", orient.options.experiment.target_deg, "Target heading in degrees")->required();
  add_run_options(orient_cmd, orient, "20,2,0.5");
  auto* path_cmd = run_cmd->add_subcommand("path", "Drive through waypoints (the paper's figure 11)");
  path_cmd->add_option("--waypoints", path.waypoints, "\"X,Y;X,Y;...\" in metres")->capture_default_str();
  path_cmd->add_option("--tolerance", path.options.experiment.path.tolerance_m, "Arrival tolerance in metres")
      ->capture_default_str();
  path_cmd->add_option("--kp", path.options.experiment.path.kp, "Linear gain (1/s)")->capture_default_str();
  path_cmd->add_option("--v-max", path.options.experiment.path.v_max_m_s, "Speed cap in m/s")->capture_default_str();
  path_cmd->add_option("--heading-source", path.heading_source, "odometry, compass or fused")
      ->check(CLI::IsMember({"odometry", "compass", "fused"}))
      ->capture_default_str();
  add_run_options(path_cmd, path, "4.7,0.025,1.01");

  // Every subcommand takes --log-level too, wherever it is written.
  for (auto* cmd : {info_cmd, fuzzy_cmd, surface_cmd, export_cmd, orient_cmd, path_cmd}) {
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
  if (*run_cmd) {
    const bool is_path = static_cast<bool>(*path_cmd);
    RunCli& r = is_path ? path : orient;
    auto& e = r.options.experiment;
    e.kind = is_path ? daemon::ExperimentKind::Path : daemon::ExperimentKind::Orientation;
    auto& fuzzy_params = is_path ? e.path.fuzzy : e.orientation.fuzzy;
    if (!r.gains.empty() && !parse_gains(r.gains, fuzzy_params)) {
      std::fprintf(stderr, "nxtloop run: --gains %s: expected GE,GR,GU, e.g. 20,2,0.5\n", r.gains.c_str());
      return 2;
    }
    if (r.L > 0) fuzzy_params.L = fuzzy_params.H = r.L;
    if (is_path) {
      auto w = daemon::parse_waypoints(r.waypoints);
      if (!w) {
        std::fprintf(stderr, "nxtloop run: %s\n", w.error().c_str());
        return 2;
      }
      e.waypoints = std::move(*w);
      e.heading_source = *daemon::parse_heading_source(r.heading_source);
      e.max_cycles = r.iterations;
      e.max_duration_s = r.iterations == 0 && r.duration == 0 ? 60.0 : r.duration;
    } else {
      e.max_cycles = r.iterations == 0 && r.duration == 0 ? 300 : r.iterations;
      e.max_duration_s = r.duration;
    }
    r.options.progress = !r.no_progress;
    struct sigaction sa {};
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    ::sigaction(SIGINT, &sa, nullptr);
    ::sigaction(SIGTERM, &sa, nullptr);
    ::signal(SIGPIPE, SIG_IGN);
    return daemon::run_run(r.options, g_stop_signal, stdout, stderr);
  }
  return 2;
}
