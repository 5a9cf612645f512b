// SPDX-License-Identifier: GPL-3.0-or-later
// nxtloop: one robot, and the controller, from the command line.
//
// Every bad option or value exits with status 2 and one line on standard error that names
// the option and says what it accepts. Numbers are finite: "inf", "nan" and values that
// overflow a double ("1e309") are refused wherever a number is read.
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <charconv>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <limits>
#include <optional>

#include "control/gain_limits.hpp"
#include "daemon/cli/adapters_command.hpp"
#include "daemon/cli/compare_command.hpp"
#include "daemon/cli/fuzzy_commands.hpp"
#include "daemon/cli/helper_command.hpp"
#include "daemon/cli/info_command.hpp"
#include "daemon/cli/run_command.hpp"
#include "protocol/brick_spec.hpp"
#include "protocol/logging.hpp"
#include "sim/link_latency.hpp"

namespace {

// The most cycles one run keeps (its rows are in memory for the summary and the plot).
constexpr std::uint64_t kMaxCycles = 1'000'000;

// A finite number taking all of s ("inf", "nan" and overflow refused).
bool parse_finite(std::string_view s, double& out) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return false;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc{} && end == s.data() + s.size() && std::isfinite(out);
}

// The message of a refused value: "expected WHAT, not 'VALUE'" (CLI11 puts "--option: " first).
std::string refused(std::string_view what, const std::string& value) {
  return fmt::format("expected {}, not '{}'", what, value);
}

// A finite number in [lo, hi]; above lo, not at it, when lo_open.
CLI::Validator number_in(double lo, double hi, bool lo_open, std::string what) {
  return CLI::Validator{[=](std::string& s) {
                          double v = 0;
                          const bool ok =
                              parse_finite(s, v) && (lo_open ? v > lo : v >= lo) && v <= hi;
                          return ok ? std::string{} : refused(what, s);
                        },
                        ""};
}

// Any finite number.
CLI::Validator finite_number() {
  return number_in(-std::numeric_limits<double>::max(), std::numeric_limits<double>::max(), false,
                   "a finite number");
}

// A whole number in [lo, hi], digits only.
CLI::Validator whole_in(std::uint64_t lo, std::uint64_t hi, std::string what) {
  return CLI::Validator{[=](std::string& s) {
                          std::uint64_t v = 0;
                          const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
                          const bool ok = !s.empty() && s.front() != '-' && ec == std::errc{} &&
                                          end == s.data() + s.size() && v >= lo && v <= hi;
                          return ok ? std::string{} : refused(what, s);
                        },
                        ""};
}

// One of a few words.
CLI::Validator one_of(std::vector<std::string> words, std::string what) {
  return CLI::Validator{[=](std::string& s) {
                          for (const auto& w : words) {
                            if (s == w) return std::string{};
                          }
                          return refused(what, s);
                        },
                        ""};
}

// A string a parser accepts; the parser's own message when it does not.
template <class Parse>
CLI::Validator parsed_by(Parse parse) {
  return CLI::Validator{[=](std::string& s) {
                          auto r = parse(s);
                          return r ? std::string{} : std::string{r.error()};
                        },
                        ""};
}

const std::string kLogLevels = "trace, debug (every telegram in hex), info, warn, error or off";

CLI::Validator log_level_word() {
  return CLI::Validator{[](std::string& s) {
                          return nxtloop::logging::parse_level(s) ? std::string{}
                                                                  : refused(kLogLevels, s);
                        },
                        ""};
}

struct ControllerOptions {
  std::optional<double> L, H, ge, gr, gu;
  std::string experiment = "orientation";
  std::string law = "compensated";
  std::string method = "closed";
};

// The fuzzy PD's parameters, on every subcommand that takes a controller: by default those
// `nxtloop run EXPERIMENT --law LAW` uses, each one replaced by its option when given.
void add_controller_options(CLI::App* cmd, ControllerOptions& o) {
  const auto positive = number_in(0, 1e9, true, "a positive number");
  cmd->add_option("--experiment", o.experiment,
                  "Start from the gains this experiment's loop uses: orientation or path")
      ->check(one_of({"orientation", "path"}, "orientation or path"))
      ->capture_default_str();
  cmd->add_option("--law", o.law, "...under this law: compensated (rate per second) or paper (per sample)")
      ->check(one_of({"paper", "compensated"}, "paper or compensated"))
      ->capture_default_str();
  cmd->add_option("--L", o.L, "Half-width of the input universe (positive; default 360)")->check(positive);
  cmd->add_option("--ge", o.ge, "Error gain Ge (default: the loop's)")->check(finite_number());
  cmd->add_option("--gr", o.gr, "Rate gain Gr (default: the loop's)")->check(finite_number());
  cmd->add_option("--gu", o.gu, "Output gain Gu (default: the loop's)")->check(finite_number());
  cmd->add_option("--H", o.H, "Output singleton magnitude (positive; default: L)")->check(positive);
  cmd->add_option("--method", o.method,
                  "closed (the 20-region closed form) or rules (the four rules)")
      ->check(one_of({"closed", "rules"}, "closed or rules"))
      ->capture_default_str();
}

nxtloop::control::FuzzyPdParams resolved(const ControllerOptions& o) {
  using namespace nxtloop::daemon;
  ExperimentConfig c;
  c.law = *parse_control_law(o.law);
  const auto kind = *parse_experiment(o.experiment);
  auto p = law_fuzzy_params(c, kind);
  if (o.L) p.L = *o.L;
  if (o.ge) p.Ge = *o.ge;
  if (o.gr) p.Gr = *o.gr;
  if (o.gu) p.Gu = *o.gu;
  p.H = o.H ? *o.H : p.L;
  return p;
}

nxtloop::control::FuzzyPdMethod method(const ControllerOptions& o) {
  return o.method == "rules" ? nxtloop::control::FuzzyPdMethod::Rules
                             : nxtloop::control::FuzzyPdMethod::ClosedForm;
}

std::atomic<int> g_stop_signal{0};
void on_signal(int sig) {
  g_stop_signal = sig;
}

// "GE,GR,GU": three finite numbers.
bool parse_gains(const std::string& text, nxtloop::control::FuzzyPdParams& p) {
  double g[3] = {0, 0, 0};
  std::string_view rest{text};
  for (int i = 0; i < 3; ++i) {
    const auto comma = rest.find(',');
    if ((i < 2) != (comma != std::string_view::npos)) return false;
    if (!parse_finite(rest.substr(0, comma), g[i])) return false;
    rest = i < 2 ? rest.substr(comma + 1) : std::string_view{};
  }
  p.Ge = g[0], p.Gr = g[1], p.Gu = g[2];
  return true;
}

struct RunCli {
  nxtloop::daemon::RunOptions options;
  std::uint64_t iterations = 0;
  double duration = 0;
  std::string rate = "auto";
  std::string law = "compensated";
  std::string gains;
  double L = 0;
  std::string waypoints = "1,1";
  std::string heading_source = "odometry";
  std::string mode = "auto";
  std::string controller = "fuzzy-pd";
  std::string pid;
  bool no_progress = false;
  // nxtloop compare:
  std::vector<std::string> controllers;
  std::string out_dir = "compare";
};

constexpr const char* kControllerHelp =
    "fuzzy-pd (the paper's fuzzy PD, with --gains), pid (the linear PID: --pid KP,KI,KD, default the fuzzy PD's "
    "linear equivalent near zero error) or FILE.fll / FILE.fis (a fuzzy system, run by fuzzylite: inputs error and "
    "rate, one output; control/README.md section 7)";
constexpr const char* kPidHelp =
    "With --controller pid: KP,KI,KD in the law's units (error in degrees, rate per second under the compensated "
    "law, per sample under the paper's; KI per sample of summed error)";

void add_run_options(CLI::App* cmd, RunCli& r, const std::string& paper_gains, const std::string& compensated_gains,
                     bool compare) {
  auto& o = r.options;
  cmd->add_option("--iterations", r.iterations,
                  fmt::format("Number of cycles, 1 to {}", kMaxCycles))
      ->check(whole_in(1, kMaxCycles,
                       fmt::format("a whole number of cycles from 1 to {}", kMaxCycles)));
  cmd->add_option("--duration", r.duration, "Seconds to run (of the run's clock), up to 86400")
      ->check(number_in(0, 86400, true, "a number of seconds above 0, at most 86400"));
  cmd->add_option("--rate", r.rate,
                  "Cycles a second: auto (probe the link at set-up and run at the highest rate it "
                  "sustains with margin, at most 100 Hz) or HZ in (0, 1000]")
      ->check(CLI::Validator{[](std::string& s) {
                               double v = 0;
                               const bool ok =
                                   s == "auto" || (parse_finite(s, v) && v > 0 && v <= 1000);
                               return ok ? std::string{}
                                         : refused("auto or a number of Hz in (0, 1000]", s);
                             },
                             ""})
      ->capture_default_str();
  cmd->add_option("--law", r.law,
                  "The control law: compensated (holds under delay at any rate) or paper (the "
                  "paper's per-sample rate)")
      ->check(one_of({"paper", "compensated"}, "paper or compensated"))
      ->capture_default_str();
  cmd->add_option("--brick", o.brick,
                  std::string{"The brick: "} + std::string{nxtloop::protocol::kBrickSpecForms})
      ->check(
          parsed_by([](const std::string& s) { return nxtloop::protocol::parse_brick_spec(s); }))
      ->capture_default_str();
  cmd->add_option("--gains", r.gains,
                  "GE,GR,GU in the law's units: compensated, Gr per degree a second (default " + compensated_gains +
                      "); paper, Gr per sample (default " + paper_gains + ", the paper's)")
      ->check(CLI::Validator{
          [](std::string& s) {
            nxtloop::control::FuzzyPdParams p;
            return parse_gains(s, p) ? std::string{}
                                     : refused("GE,GR,GU, three finite numbers, e.g. 20,2,0.5", s);
          },
          ""});
  cmd->add_option("--L", r.L, "Half-width of the fuzzy universe (default 360); H = L")
      ->check(number_in(0, 1e6, true, "a positive number, at most 1e6"));
  if (compare) {
    cmd->add_option("--controllers", r.controllers,
                    "Two to eight controllers, comma-separated, each as --controller takes it (fuzzy-pd, pid, "
                    "FILE.fll, FILE.fis): e.g. fuzzy-pd,pid")
        ->required()
        ->delimiter(',');
    cmd->add_option("--out-dir", r.out_dir, "The folder for each run's CSV and the table (compare.csv)")
        ->capture_default_str();
    cmd->add_option("--plot", o.plot, "The figure (default: OUT_DIR/compare.png)");
  } else {
    cmd->add_option("--csv", o.csv, "Write every cycle to this CSV file");
    cmd->add_option("--plot", o.plot,
                    "Draw the paper's figure to this PNG, from the run's CSV (without --csv the CSV "
                    "is kept next to it: the plot's name with .csv)");
  }
  cmd->add_option("--clock", o.clock, "sim (default for emu) or real (always for a real brick)")
      ->check(one_of({"sim", "real"}, "sim or real"));
  cmd->add_option("--timeout", o.timeout_ms, "Milliseconds to wait for each reply, 1 to 60000")
      ->check(whole_in(1, 60000, "a whole number of milliseconds from 1 to 60000"))
      ->capture_default_str();
  cmd->add_option("--emu-latency", o.emu_latency, "emu only: none, usb, bt or REPLY_MS[:GAP_MS]")
      ->check(parsed_by([](const std::string& s) { return nxtloop::sim::parse_link_latency(s); }))
      ->capture_default_str();
  cmd->add_option("--emu-heading", o.emu_heading_deg,
                  "emu only: the compass heading at the start, 0 to 360")
      ->check(number_in(0, 360, false, "degrees from 0 to 360"))
      ->capture_default_str();
  cmd->add_option("--robot", o.robot_file, "emu only: a robot file (TOML)");
  cmd->add_option("--seed", o.seed, "emu only: seed of the noise and latency")
      ->check(whole_in(0, std::numeric_limits<std::uint64_t>::max(), "a whole number, 0 or more"))
      ->capture_default_str();
  cmd->add_option("--mode", r.mode,
                  "auto (the brick helper where the brick can push its samples, a Bluetooth stream, "
                  "and it can be uploaded and started; else direct), direct (direct commands "
                  "only) or helper (the helper, or fail; over USB it reads one sample a cycle)")
      ->check(one_of({"auto", "direct", "helper"}, "auto, direct or helper"))
      ->capture_default_str();
  cmd->add_option("--helper-file", o.helper_file,
                  "The brick helper's .rxe to upload (default: the one built with nxtloop)");
  cmd->add_option("--helper-watchdog", o.experiment.helper_watchdog_ms,
                  "Milliseconds without a command before the helper stops the motors itself, 50 to 10000 "
                  "(at least 3 cycles of the loop)")
      ->check(number_in(50, 10000, false, "milliseconds from 50 to 10000"))
      ->capture_default_str();
  if (!compare) cmd->add_option("--controller", r.controller, kControllerHelp)->capture_default_str();
  cmd->add_option("--pid", r.pid, compare ? std::string{"For the pid among --controllers: "} + kPidHelp : kPidHelp);
  if (!compare) cmd->add_flag("--no-progress", r.no_progress, "No live progress line");
}

// `nxtloop run` and `nxtloop compare`: an orientation and a path subcommand under `parent`.
std::pair<CLI::App*, CLI::App*> add_experiment_commands(CLI::App* parent, RunCli& orient, RunCli& path, bool compare) {
  auto* orient_cmd = parent->add_subcommand(
      "orientation", compare ? "Turn in place to a compass heading, once for each controller"
                             : "Turn in place to a compass heading (the paper's figure 9: nxtloop run orientation "
                               "--target 90)");
  orient_cmd
      ->add_option("--target", orient.options.experiment.target_deg, "Target heading in degrees, -360 to 360")
      ->required()
      ->check(number_in(-360, 360, false, "degrees from -360 to 360"));
  add_run_options(orient_cmd, orient, "20,2,0.5", "20,0.3,0.3", compare);
  auto* path_cmd = parent->add_subcommand(
      "path", compare ? "Drive through waypoints, once for each controller"
                      : "Drive through waypoints (the paper's figure 11)");
  path_cmd->add_option("--waypoints", path.waypoints, "\"X,Y;X,Y;...\" in metres")
      ->check(parsed_by([](const std::string& s) { return nxtloop::daemon::parse_waypoints(s); }))
      ->capture_default_str();
  path_cmd
      ->add_option("--tolerance", path.options.experiment.path.tolerance_m, "Arrival tolerance in metres, 0.001 to 1")
      ->check(number_in(0.001, 1, false, "metres from 0.001 to 1"))
      ->capture_default_str();
  path_cmd->add_option("--kp", path.options.experiment.path.kp, "Linear gain (1/s), in (0, 100]")
      ->check(number_in(0, 100, true, "a number in (0, 100]"))
      ->capture_default_str();
  path_cmd->add_option("--v-max", path.options.experiment.path.v_max_m_s, "Speed cap in m/s, in (0, 2]")
      ->check(number_in(0, 2, true, "metres a second in (0, 2]"))
      ->capture_default_str();
  path_cmd->add_option("--heading-source", path.heading_source, "odometry, compass or fused")
      ->check(one_of({"odometry", "compass", "fused"}, "odometry, compass or fused"))
      ->capture_default_str();
  add_run_options(path_cmd, path, "4.7,0.025,1.01", "4.7,0.00025,1.01", compare);
  return {orient_cmd, path_cmd};
}

// The command line's run options into the experiment (each value was checked while parsing).
void resolve_run(RunCli& r, bool is_path) {
  namespace daemon = nxtloop::daemon;
  auto& e = r.options.experiment;
  e.kind = is_path ? daemon::ExperimentKind::Path : daemon::ExperimentKind::Orientation;
  auto& fuzzy_params = is_path ? e.path.fuzzy : e.orientation.fuzzy;
  if (!r.gains.empty()) parse_gains(r.gains, fuzzy_params);
  e.gains_given = !r.gains.empty();
  if (r.L > 0) fuzzy_params.L = fuzzy_params.H = r.L;
  e.rate_auto = r.rate == "auto";
  if (!e.rate_auto) parse_finite(r.rate, e.rate_hz);
  e.law = *daemon::parse_control_law(r.law);
  e.mode = *daemon::parse_link_mode(r.mode);
  if (is_path) {
    e.waypoints = std::move(*daemon::parse_waypoints(r.waypoints));
    e.heading_source = *daemon::parse_heading_source(r.heading_source);
    e.max_cycles = r.iterations;
    e.max_duration_s = r.iterations == 0 && r.duration == 0 ? 60.0 : r.duration;
  } else {
    e.max_cycles = r.iterations == 0 && r.duration == 0 ? 300 : r.iterations;
    e.max_duration_s = r.duration;
  }
  r.options.progress = !r.no_progress;
}

// --gains against the ranges of the law it is given for (control/gain_limits.hpp): known only
// once every option is read, as --law may come after --gains.
std::optional<std::string> gains_refused(const RunCli& r) {
  namespace daemon = nxtloop::daemon;
  if (r.gains.empty()) return std::nullopt;
  const auto& e = r.options.experiment;
  const auto& f = e.kind == daemon::ExperimentKind::Path ? e.path.fuzzy : e.orientation.fuzzy;
  const auto unit = e.law == daemon::ControlLaw::Compensated ? nxtloop::control::RateUnit::PerSecond
                                                             : nxtloop::control::RateUnit::PerSample;
  if (auto why = nxtloop::control::check_fuzzy_gains(unit, f.Ge, f.Gr, f.Gu)) return "--gains: " + *why;
  return std::nullopt;
}

void catch_stop_signals() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  ::sigaction(SIGINT, &sa, nullptr);
  ::sigaction(SIGTERM, &sa, nullptr);
  ::signal(SIGPIPE, SIG_IGN);
}

// "nxtloop run orientation": the program and the subcommands the command line selected.
std::string command_name(const CLI::App& app) {
  std::string name = "nxtloop";
  const CLI::App* at = &app;
  while (true) {
    const auto subs = at->get_subcommands();
    if (subs.empty()) break;
    at = subs.front();
    name += " " + at->get_name();
  }
  return name;
}

// One line, whatever CLI11's message holds.
std::string one_line(std::string s) {
  for (auto& c : s) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  while (!s.empty() && s.back() == ' ')
    s.pop_back();
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace nxtloop;
  CLI::App app{"nxtloop: real-time fuzzy control of LEGO MINDSTORMS NXT robots from a PC"};
  app.set_version_flag("--version", std::string{NXTLOOP_VERSION});
  app.require_subcommand(1);
  std::string log_level = "warn";
  app.add_option("--log-level", log_level, kLogLevels)
      ->check(log_level_word())
      ->capture_default_str();

  daemon::InfoOptions info;
  int timeout_ms = static_cast<int>(info.timeout.count());
  auto* info_cmd = app.add_subcommand(
      "info", "Show the brick's name, address, versions, battery, free flash and compass");
  info_cmd
      ->add_option("--brick", info.brick,
                   std::string{"The brick: "} + std::string{protocol::kBrickSpecForms})
      ->check(parsed_by([](const std::string& s) { return protocol::parse_brick_spec(s); }))
      ->capture_default_str();
  info_cmd->add_option("--timeout", timeout_ms, "Milliseconds to wait for each reply, 1 to 60000")
      ->check(whole_in(1, 60000, "a whole number of milliseconds from 1 to 60000"))
      ->capture_default_str();

  ControllerOptions fuzzy;
  auto* fuzzy_cmd = app.add_subcommand(
      "fuzzy",
      "Read lines \"e r\" (raw error and rate) on standard input, print u* = Gu * FPD(Ge e, Gr r) "
      "for each");
  add_controller_options(fuzzy_cmd, fuzzy);

  ControllerOptions surface;
  daemon::SurfaceOptions surface_opts;
  auto* surface_cmd =
      app.add_subcommand("surface", "Write the control surface on a grid (CSV), and plot it");
  add_controller_options(surface_cmd, surface);
  surface_cmd->add_option("--out", surface_opts.csv, "The CSV file (e, r, E, R, u)")->required();
  surface_cmd->add_option("--plot", surface_opts.plot, "A PNG of the surface and its regions");
  std::string surface_controller = "fuzzy-pd", surface_pid;
  surface_cmd->add_option("--controller", surface_controller, kControllerHelp)->capture_default_str();
  surface_cmd->add_option("--pid", surface_pid, kPidHelp);
  surface_cmd->add_option("--points", surface_opts.points, "Grid points per axis, 2 to 2001")
      ->check(whole_in(2, 2001, "a whole number of points from 2 to 2001"))
      ->capture_default_str();

  ControllerOptions exported;
  std::string format, export_out;
  auto* export_cmd =
      app.add_subcommand("export", "Write the controller for fuzzylite (FLL) or MATLAB (.fis)");
  add_controller_options(export_cmd, exported);
  export_cmd->add_option("--format", format, "fll or fis")
      ->required()
      ->check(one_of({"fll", "fis"}, "fll or fis"));
  export_cmd->add_option("--out", export_out, "The file (default: standard output)");

  auto* run_cmd = app.add_subcommand("run", "Run one experiment of the paper on one robot");
  run_cmd->require_subcommand(1);
  RunCli orient, path;
  auto [orient_cmd, path_cmd] = add_experiment_commands(run_cmd, orient, path, false);

  auto* compare_cmd = app.add_subcommand(
      "compare", "Run one experiment on the emulated brick once for each controller, same seed: one figure, one table");
  compare_cmd->require_subcommand(1);
  RunCli compare_orient, compare_path;
  auto [compare_orient_cmd, compare_path_cmd] = add_experiment_commands(compare_cmd, compare_orient, compare_path, true);

  daemon::AdaptersOptions adapters_opts;
  auto* adapters_cmd = app.add_subcommand(
      "adapters", "List the Bluetooth adapters, and which robots of a classroom use each (at most 7 an adapter)");
  adapters_cmd->add_option("--config", adapters_opts.config, "nxtloopd's configuration, to count its robots per adapter");

  daemon::HelperOptions helper_opts;
  int helper_timeout_ms = 1000;
  auto* helper_cmd = app.add_subcommand(
      "helper", "Manage the brick helper program on a brick: install, status or remove");
  helper_cmd->add_option("action", helper_opts.action, "install, status or remove")
      ->required()
      ->check(one_of({"install", "status", "remove"}, "install, status or remove"));
  helper_cmd
      ->add_option("--brick", helper_opts.brick,
                   std::string{"The brick: "} + std::string{protocol::kBrickSpecForms})
      ->required()
      ->check(parsed_by([](const std::string& s) { return protocol::parse_brick_spec(s); }));
  helper_cmd->add_option("--helper-file", helper_opts.helper_file,
                         "install: the .rxe to upload (default: the one built with nxtloop)");
  helper_cmd->add_flag("--force", helper_opts.force, "install: upload even if the brick has this version");
  helper_cmd->add_option("--timeout", helper_timeout_ms, "Milliseconds to wait for each reply, 1 to 60000")
      ->check(whole_in(1, 60000, "a whole number of milliseconds from 1 to 60000"))
      ->capture_default_str();

  // Every subcommand takes --log-level too, wherever it is written.
  for (auto* cmd : {info_cmd, fuzzy_cmd, surface_cmd, export_cmd, orient_cmd, path_cmd, compare_orient_cmd,
                    compare_path_cmd, adapters_cmd, helper_cmd}) {
    cmd->add_option("--log-level", log_level, kLogLevels)->check(log_level_word());
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {  // --help, --version
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // A command that needs a subcommand and has none: say which it takes.
    const CLI::App* at = &app;
    while (!at->get_subcommands().empty())
      at = at->get_subcommands().front();
    const auto choices = at->get_subcommands([](const CLI::App*) { return true; });
    if (!choices.empty()) {
      std::string names;
      for (std::size_t i = 0; i < choices.size(); ++i) {
        names += (i == 0 ? "" : i + 1 == choices.size() ? " or " : ", ") + choices[i]->get_name();
      }
      const auto rest = at->remaining();
      fmt::print(stderr, "{}: expected a subcommand, {}{}\n", command_name(app), names,
                 rest.empty() ? std::string{} : fmt::format(", not '{}'", rest.front()));
      return 2;
    }
    const bool names_the_value = dynamic_cast<const CLI::ValidationError*>(&e) != nullptr;
    fmt::print(stderr, "{}: {}{}\n", command_name(app), one_line(e.what()),
               names_the_value ? "" : " (--help lists the options)");
    return 2;
  }

  logging::set_level(*logging::parse_level(log_level));

  if (*info_cmd) {
    info.timeout = protocol::Milliseconds{timeout_ms};
    return daemon::run_info(info, stdout, stderr);
  }
  if (*adapters_cmd) return daemon::run_adapters(adapters_opts, stdout, stderr);
  if (*helper_cmd) {
    helper_opts.timeout = protocol::Milliseconds{helper_timeout_ms};
    return daemon::run_helper(helper_opts, stdout, stderr);
  }
  if (*fuzzy_cmd)
    return daemon::run_fuzzy(resolved(fuzzy), method(fuzzy), std::cin, stdout, stderr);
  if (*surface_cmd) {
    auto controller = daemon::choose_controller(surface_controller, surface_pid);
    if (!controller) {
      fmt::print(stderr, "nxtloop surface: {}\n", controller.error());
      return 2;
    }
    return daemon::run_controller_surface(*controller, resolved(surface), method(surface), surface_opts, stdout,
                                          stderr);
  }
  if (*export_cmd)
    return daemon::run_export(resolved(exported), format, export_out, stdout, stderr);
  if (*run_cmd) {
    const bool is_path = static_cast<bool>(*path_cmd);
    RunCli& r = is_path ? path : orient;
    resolve_run(r, is_path);
    if (auto why = gains_refused(r)) {
      fmt::print(stderr, "{}: {}\n", command_name(app), *why);
      return 2;
    }
    auto controller = daemon::choose_controller(r.controller, r.pid);
    if (!controller) {
      fmt::print(stderr, "{}: {}\n", command_name(app), controller.error());
      return 2;
    }
    r.options.experiment.controller = std::move(*controller);
    if (!r.gains.empty() && r.options.experiment.controller.file) {
      fmt::print(stderr, "{}: warning: --gains has no effect on a controller from a file (its gains are in it)\n",
                 command_name(app));
    }
    catch_stop_signals();
    return daemon::run_run(r.options, g_stop_signal, stdout, stderr);
  }
  if (*compare_cmd) {
    const bool is_path = static_cast<bool>(*compare_path_cmd);
    RunCli& r = is_path ? compare_path : compare_orient;
    resolve_run(r, is_path);
    if (auto why = gains_refused(r)) {
      fmt::print(stderr, "{}: {}\n", command_name(app), *why);
      return 2;
    }
    daemon::CompareOptions c;
    c.run = r.options;
    c.controllers = r.controllers;
    c.pid = r.pid;
    c.out_dir = r.out_dir;
    c.plot = r.options.plot;
    catch_stop_signals();
    return daemon::run_compare(c, g_stop_signal, stdout, stderr);
  }
  return 2;
}
