// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/cli/run_command.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <filesystem>

#include "daemon/loop/brick_connection.hpp"
#include "daemon/cli/helper_scripts.hpp"
#include "protocol/brick_client.hpp"
#include "protocol/helper_client.hpp"
#include "sim/robot_config.hpp"
#include "sim/sim_clock.hpp"

namespace nxtloop::daemon {
namespace {

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(std::min<double>(v.size() - 1, std::floor(p * (v.size() - 1) + 0.5)));
  return v[i];
}

// The most cycles a run keeps: its rows stay in memory for the summary and the plot (the
// command line's --iterations has the same bound).
constexpr std::uint64_t kMaxRunCycles = 1'000'000;

// Where the run's CSV goes: --csv, or with --plot alone next to the plot, the plot's name
// with .csv ("o.png" -> "o.csv"), so that the figure's data is kept.
std::string csv_path(const RunOptions& o) {
  if (!o.csv.empty() || o.plot.empty()) return o.csv;
  std::filesystem::path p{o.plot};
  p.replace_extension(".csv");
  return p.string() == o.plot ? o.plot + ".csv" : p.string();
}

bool same_file(const std::string& a, const std::string& b) {
  std::error_code ec_a, ec_b;
  if (std::filesystem::equivalent(a, b, ec_a)) return true;
  const auto ca = std::filesystem::weakly_canonical(a, ec_a),
             cb = std::filesystem::weakly_canonical(b, ec_b);
  return ec_a || ec_b ? a == b : ca == cb;
}

const char* signal_name(int sig) { return sig == SIGINT ? "SIGINT" : sig == SIGTERM ? "SIGTERM" : "a signal"; }

}  // namespace

Settling settling(const std::vector<TelemetryRow>& rows) {
  Settling st;
  if (rows.empty()) return st;
  st.start_error_deg = rows.front().error_deg;
  st.final_error_deg = rows.back().error_deg;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const double e = rows[i].error_deg;
    if (std::isnan(e)) continue;
    st.overshoot_deg = std::max(st.overshoot_deg, -std::copysign(1.0, st.start_error_deg) * e);
    if (std::abs(e) > kSettleBandDeg) st.settled_at = i + 1;
  }
  return st;
}

std::string summarize(const ExperimentConfig& cfg, const std::vector<TelemetryRow>& rows, const RunReport& report) {
  std::string s;
  const auto n = rows.size();
  const double rate = report.rate_hz > 0 ? report.rate_hz : cfg.rate_hz;
  s += fmt::format("cycles           {} at {:.4g} Hz ({:.2f} s)\n", n, rate, n ? rows.back().t_s : 0.0);
  if (report.probe.measured) {
    const auto& p = report.probe;
    const bool paced = report.helper && p.replies_per_cycle == 0;
    s += fmt::format("rate             {:.4g} Hz, {}; round trip {:.2f} ms mean, {:.2f} max", rate,
                     paced ? fmt::format("the brick helper's period of {:g} ms ({})", 1000.0 / rate,
                                         cfg.rate_auto ? "auto: 10 ms, 20 ms with the compass" : "from --rate")
                     : cfg.rate_auto ? fmt::format("chosen by the link probe (at most {:g})", cfg.rate_hz_cap)
                                     : fmt::format("as asked (the link sustains about {:.4g})", p.sustainable_hz),
                     p.rtt_mean_ms, p.rtt_max_ms);
    if (p.compass_ms > 0) s += fmt::format("; compass read {:.1f} ms", p.compass_ms);
    s += fmt::format("; a cycle {:.1f} ms ({:g} replies)\n", p.cycle_ms, p.replies_per_cycle);
  }
  if (!report.rate_warning.empty()) s += fmt::format("warning          {}\n", report.rate_warning);
  if (!report.mode_note.empty()) s += fmt::format("mode             {}\n", report.mode_note);
  s += fmt::format("controller       {}\n", describe(cfg.controller));
  if (n == 0) return s;
  if (cfg.kind == ExperimentKind::Orientation) {
    const auto st = settling(rows);
    s += fmt::format("final error      {:.1f} deg (target {:.1f} deg, start error {:.1f} deg)\n", st.final_error_deg,
                     rows.back().target_deg, st.start_error_deg);
    if (st.settled_at == 0) {
      s += "settled (2 deg)  from the start\n";
    } else if (st.settled_at < n) {
      s += fmt::format("settled (2 deg)  after {:.2f} s (cycle {})\n", rows[st.settled_at].t_s, st.settled_at);
    } else {
      s += "settled (2 deg)  no\n";
    }
    s += fmt::format("overshoot        {:.1f} deg\n", st.overshoot_deg);
  } else {
    double travelled = 0;
    for (std::size_t i = 1; i < n; ++i) {
      if (!std::isnan(rows[i].x_m) && !std::isnan(rows[i - 1].x_m)) {
        travelled += std::hypot(rows[i].x_m - rows[i - 1].x_m, rows[i].y_m - rows[i - 1].y_m);
      }
    }
    const auto& last = rows.back();
    const auto& goal = cfg.waypoints.back();
    s += fmt::format("final position   ({:.3f}, {:.3f}) m, {:.1f} cm from the last waypoint ({:.2f}, {:.2f})\n",
                     last.x_m, last.y_m, 100.0 * std::hypot(goal.x() - last.x_m, goal.y() - last.y_m), goal.x(), goal.y());
    s += fmt::format("travelled        {:.3f} m\n", travelled);
  }
  double replies = 0, busy = 0;
  std::uint32_t most = 0;
  for (const auto& r : rows) replies += r.replies, most = std::max(most, r.replies), busy += r.busy_ms;
  busy /= static_cast<double>(n);
  s += fmt::format("replies/cycle    {:.2f} mean, {} at most\n", replies / static_cast<double>(n), most);
  if (report.helper && report.probe.replies_per_cycle == 0) {
    s += fmt::format("cycle busy       {:.2f} ms mean from a sample's arrival to the command sent (the brick's "
                     "period sets the rate)\n",
                     busy);
  } else {
    s += fmt::format("cycle busy       {:.2f} ms mean: this link allows about {:.0f} Hz\n", busy,
                     busy > 0 ? 1000.0 / busy : 0.0);
  }
  if (report.helper && report.probe.replies_per_cycle == 0) {
    s += fmt::format("lateness         none: the brick's samples pace the loop (their delay is below); {} timeouts\n",
                     report.timeouts);
  } else {
    s += fmt::format("lateness         p50 {:.3f} ms, p99 {:.3f} ms, max {:.3f} ms; {} late cycles, {} deadlines skipped, {} timeouts\n",
                     percentile(report.lateness_ms, 0.5), percentile(report.lateness_ms, 0.99),
                     percentile(report.lateness_ms, 1.0), report.late_cycles, report.skipped_deadlines, report.timeouts);
  }
  if (report.controller_not_a_number > 0) {
    s += fmt::format("warning          the controller answered not-a-number {} times (no rule fired): those "
                     "cycles commanded 0\n",
                     report.controller_not_a_number);
  }
  if (cfg.uses_compass()) {
    s += fmt::format("stale samples    {} of {} cycles used the previous compass reading\n", report.stale_samples, n);
  }
  if (report.host.cycles > 0) {
    const auto& h = report.host;
    const double c = static_cast<double>(h.cycles);
    s += fmt::format("host cost        {:.0f} us CPU a cycle (user + system, whole process), {:.2f} voluntary and {:.2f} "
                     "involuntary context switches a cycle; cycles {} to {}, start-up left out\n",
                     h.cpu_us_per_cycle(), h.voluntary_switches / c, h.involuntary_switches / c,
                     HostCost::kHostCostWarmup, HostCost::kHostCostWarmup + h.cycles);
  }
  if (report.helper) {
    std::vector<double> link, dt;
    for (const auto& r : rows) {
      if (!std::isnan(r.link_ms)) link.push_back(r.link_ms);
      if (!std::isnan(r.sample_dt_ms)) dt.push_back(r.sample_dt_ms);
    }
    s += fmt::format("helper samples   brick interval p50 {:.1f} ms, max {:.1f} ms; link delay p50 {:.1f} ms, p99 {:.1f} "
                     "ms; {} lost, {} skipped, {} with the watchdog tripped\n",
                     percentile(dt, 0.5), percentile(dt, 1.0), percentile(link, 0.5), percentile(link, 0.99),
                     report.helper_samples_lost, report.helper_samples_skipped, report.watchdog_samples);
  }
  return s;
}

int run_run(const RunOptions& o, const std::atomic<int>& stop_signal, std::FILE* out, std::FILE* err,
            RunOutcome* outcome) {
  auto bad = [&](const std::string& why) {
    fmt::print(err, "nxtloop run: {}\n", why);
    return 2;
  };
  // The options, checked again here for callers other than the command line (which
  // refuses them first, naming the option): each bad one is one line and status 2.
  const auto& e = o.experiment;
  auto spec = protocol::parse_brick_spec(o.brick);
  if (!spec) return bad("--brick: " + spec.error());
  const bool emulated = std::holds_alternative<protocol::EmulatorSpec>(*spec);
  const std::string clock_kind = o.clock.empty() ? (emulated ? "sim" : "real") : o.clock;
  if (clock_kind != "sim" && clock_kind != "real") return bad("--clock: expected sim or real");
  if (clock_kind == "sim" && !emulated)
    return bad("--clock sim needs --brick emu: a real brick runs in real time");
  if (e.rate_auto && !(e.rate_hz_cap > 0 && e.rate_hz_cap <= 1000)) {
    return bad("--rate auto: the cap must be in (0, 1000] Hz");
  }
  if (!(e.rate_hz > 0 && e.rate_hz <= 1000)) {
    return bad(
        fmt::format("--rate: expected auto or a number of Hz in (0, 1000], not {}", e.rate_hz));
  }
  if (!(std::abs(e.target_deg) <= 360))
    return bad(fmt::format("--target: expected degrees from -360 to 360, not {}", e.target_deg));
  if (e.kind == ExperimentKind::Path) {
    if (e.waypoints.empty()) return bad("--waypoints is empty");
    for (const auto& w : e.waypoints) {
      if (!w.allFinite())
        return bad("--waypoints: expected finite numbers, \"X,Y;X,Y;...\" in metres");
    }
    if (!(e.path.tolerance_m >= 0.001 && e.path.tolerance_m <= 1))
      return bad("--tolerance: expected metres from 0.001 to 1");
    if (!(e.path.kp > 0 && e.path.kp <= 100)) return bad("--kp: expected a number in (0, 100]");
    if (!(e.path.v_max_m_s > 0 && e.path.v_max_m_s <= 2))
      return bad("--v-max: expected metres a second in (0, 2]");
  }
  if (e.max_cycles == 0 && e.max_duration_s <= 0 && e.kind == ExperimentKind::Orientation) {
    return bad("an orientation run needs --iterations or --duration");
  }
  if (e.max_cycles > kMaxRunCycles) {
    return bad(fmt::format("--iterations: expected a whole number of cycles from 1 to {}, not {}",
                           kMaxRunCycles, e.max_cycles));
  }
  if (!(e.max_duration_s >= 0 && e.max_duration_s <= 86400)) {
    return bad(
        fmt::format("--duration: expected a number of seconds above 0, at most 86400, not {}",
                    e.max_duration_s));
  }
  // Every row stays in memory for the summary and the plot: a run is at most kMaxRunCycles.
  const double most_hz = e.rate_auto ? e.rate_hz_cap : e.rate_hz;
  if (e.max_duration_s > 0 && (e.max_cycles == 0 || e.max_cycles > kMaxRunCycles) &&
      e.max_duration_s * most_hz > static_cast<double>(kMaxRunCycles)) {
    return bad(fmt::format(
        "--duration {:g} s at {:g} Hz is over {} cycles: ask for fewer seconds, or --iterations",
        e.max_duration_s, most_hz, kMaxRunCycles));
  }
  if (!(o.timeout_ms >= 1 && o.timeout_ms <= 60000)) {
    return bad(
        fmt::format("--timeout: expected a whole number of milliseconds from 1 to 60000, not {}",
                    o.timeout_ms));
  }
  if (!(o.emu_heading_deg >= 0 && o.emu_heading_deg <= 360)) {
    return bad(
        fmt::format("--emu-heading: expected degrees from 0 to 360, not {}", o.emu_heading_deg));
  }
  const auto& fuzzy = e.kind == ExperimentKind::Path ? e.path.fuzzy : e.orientation.fuzzy;
  if (const char* why = fuzzy.invalid()) return bad(fmt::format("--gains or --L: {}", why));
  const std::string csv = csv_path(o);
  if (!o.plot.empty() && same_file(csv, o.plot))
    return bad("--plot and --csv name the same file: give each its own");

  sim::InProcessBrickOptions emu;
  emu.seed = o.seed;
  emu.faults = o.emu_faults;
  if (!o.robot_file.empty()) {
    auto robot = sim::load_robot_config(o.robot_file);
    if (!robot) return bad("--robot: " + robot.error());
    emu.robot = std::move(*robot);
  }
  emu.robot.compass.initial_heading_deg = o.emu_heading_deg;
  auto latency = sim::parse_link_latency(o.emu_latency);
  if (!latency) return bad("--emu-latency: " + latency.error());
  emu.latency = *latency;

  sim::SimClock sim_clock;
  protocol::SteadyClock real_clock;
  protocol::Clock& clock = clock_kind == "sim" ? static_cast<protocol::Clock&>(sim_clock) : real_clock;
  const std::string brick = protocol::to_string(*spec);

  const bool tty = o.progress && ::isatty(::fileno(err));
  auto last_print = std::chrono::steady_clock::now() - std::chrono::seconds{1};
  const bool orientation = o.experiment.kind == ExperimentKind::Orientation;
  auto writer = TelemetryWriter::open(csv, [&, tty](const TelemetryRow& r) {
    if (!tty) return;
    const auto now = std::chrono::steady_clock::now();
    if (now - last_print < std::chrono::milliseconds{100}) return;
    last_print = now;
    if (orientation) {
      fmt::print(err, "\rcycle {:6}  t {:7.2f} s  error {:7.1f} deg  power A {:4.0f} B {:4.0f}   ", r.cycle, r.t_s,
                 r.error_deg, r.power_a, r.power_b);
    } else {
      fmt::print(err, "\rcycle {:6}  t {:7.2f} s  distance {:6.3f} m  power A {:4.0f} B {:4.0f}   ", r.cycle, r.t_s,
                 r.distance_m, r.power_a, r.power_b);
    }
    std::fflush(err);
  });
  if (!writer) return bad(writer.error());
  // Without a progress line nothing waits for the rows before the end: the writer wakes once
  // a second (or every kWakeRows rows), not four times.
  if (!tty) (*writer)->set_wake_interval(TelemetryWriter::kIdleWakeSeconds);

  auto connection = connect_brick(*spec, clock, emu);
  if (!connection) {
    (*writer)->finish();
    fmt::print(err, "nxtloop: brick {}: {}\n", brick, connection.error().message());
    return 1;
  }
  protocol::BrickClient client{connection->link(), protocol::ClientOptions{protocol::Milliseconds{o.timeout_ms}, &clock}};
  ExperimentConfig config = o.experiment;
  if (config.mode != LinkMode::Direct) {
    auto rxe = protocol::load_helper_file(o.helper_file);
    if (rxe) {
      config.helper_rxe = std::move(*rxe);
    } else {
      if (config.mode == LinkMode::Helper || !o.helper_file.empty()) {
        (*writer)->finish();
        return bad((o.helper_file.empty() ? "--mode helper: " : "--helper-file: ") + rxe.error());
      }
      config.helper_unavailable = rxe.error();
    }
  }
  Experiment experiment{client, clock, config};
  const auto report = run_experiment(experiment, clock, **writer, stop_signal, [&](const Experiment& e) {
    // Which mode, and why, in one line; one clear warning when the rate asked for is more
    // than the link sustains.
    if (o.experiment.mode != LinkMode::Direct) fmt::print(err, "nxtloop: mode: {}\n", e.mode_note());
    if (!e.rate_warning().empty()) fmt::print(err, "nxtloop: warning: {}\n", e.rate_warning());
  });
  const auto& rows = (*writer)->finish();
  if (tty) fmt::print(err, "\n");

  if (outcome) {
    outcome->rows = rows;
    outcome->report = report;
  } else {
    fmt::print(out, "{}", summarize(o.experiment, rows, report));
    if (!csv.empty()) fmt::print(out, "csv              {}\n", csv);
  }
  if (!o.plot.empty() && !rows.empty()) {
    const int status = run_script("plot_run.py", {csv, o.plot});
    if (status == 0) {
      fmt::print(out, "plot             {}\n", o.plot);
    } else {
      fmt::print(err,
                 "nxtloop: plotting failed ({}): is python3-matplotlib installed? (scripts/setup); "
                 "the run is in {}\n",
                 status, csv);
    }
  }
  const std::string stop_note =
      report.motors_stopped ? "motors stopped" : fmt::format("motors NOT confirmed stopped ({})", report.stop_failure);
  if (report.signal != 0) {
    fmt::print(err, "nxtloop: brick {}: stopped by {}; {}\n", brick, signal_name(report.signal), stop_note);
    return 128 + report.signal;
  }
  if (!report.ok) {
    fmt::print(err, "nxtloop: brick {}: {}; {}\n", brick, report.failure, stop_note);
    return 1;
  }
  if (!report.motors_stopped) {
    fmt::print(err, "nxtloop: brick {}: {}\n", brick, stop_note);
    return 1;
  }
  return 0;
}

}  // namespace nxtloop::daemon
