// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/cli/compare_command.hpp"

#include <fmt/format.h>

#include <Eigen/Core>
#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>

#include "daemon/loop/controller_choice.hpp"
#include "daemon/cli/helper_scripts.hpp"

namespace nxtloop::daemon {
namespace {

// The distance from p to the segment a-b.
double to_segment(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const Eigen::Vector2d d = b - a;
  const double len2 = d.squaredNorm();
  const double t = len2 > 0 ? std::clamp((p - a).dot(d) / len2, 0.0, 1.0) : 0.0;
  return (p - (a + t * d)).norm();
}

// A file name from a controller's name: letters, digits, '-', '_' and '.' kept.
std::string file_stem(std::size_t i, const std::string& name) {
  std::string s = fmt::format("{}-", i + 1);
  for (char c : name) s += std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.' ? c : '_';
  return s;
}

std::string cell(double v, const char* unit) { return std::isnan(v) ? std::string{"no"} : fmt::format("{:.2f}{}", v, unit); }

}  // namespace

CompareRow measure_run(const ExperimentConfig& config, const std::vector<TelemetryRow>& rows) {
  CompareRow r;
  if (rows.empty()) return r;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const double dt = i == 0 ? config.period_s() : rows[i].t_s - rows[i - 1].t_s;
    r.energy += (std::abs(rows[i].power_a) + std::abs(rows[i].power_b)) * dt;
  }
  if (config.kind == ExperimentKind::Orientation) {
    const auto st = settling(rows);
    if (st.settled_at < rows.size()) r.settle_s = rows[st.settled_at].t_s;
    r.overshoot = st.overshoot_deg;
    r.final_error = st.final_error_deg;
    return r;
  }
  // The route: from where the robot starts (the first row's pose) through every waypoint.
  std::vector<Eigen::Vector2d> route{{rows.front().x_m, rows.front().y_m}};
  route.insert(route.end(), config.waypoints.begin(), config.waypoints.end());
  for (const auto& row : rows) {
    if (std::isnan(row.x_m)) continue;
    const Eigen::Vector2d p{row.x_m, row.y_m};
    double nearest = INFINITY;
    for (std::size_t i = 1; i < route.size(); ++i) nearest = std::min(nearest, to_segment(p, route[i - 1], route[i]));
    r.overshoot = std::max(r.overshoot, 100.0 * nearest);
  }
  const auto& last = rows.back();
  r.final_error = 100.0 * (config.waypoints.back() - Eigen::Vector2d{last.x_m, last.y_m}).norm();
  if (r.final_error <= 100.0 * config.path.tolerance_m + 1e-9) r.settle_s = last.t_s;
  return r;
}

std::string format_table(ExperimentKind kind, const std::vector<CompareRow>& rows) {
  const bool path = kind == ExperimentKind::Path;
  std::size_t width = 10;
  for (const auto& r : rows) width = std::max(width, r.controller.size());
  std::string s = fmt::format("{:<{}}  {:>12}  {:>12}  {:>12}  {:>12}\n", "controller", width,
                              path ? "arrived (s)" : "settle (s)", path ? "strayed (cm)" : "overshoot", path ? "final (cm)" : "final (deg)",
                              "energy (P s)");
  for (const auto& r : rows) {
    s += fmt::format("{:<{}}  {:>12}  {:>12.2f}  {:>12.2f}  {:>12.1f}{}\n", r.controller, width, cell(r.settle_s, ""),
                     r.overshoot, r.final_error, r.energy, r.ok ? "" : "  (the run failed)");
  }
  return s;
}

int run_compare(const CompareOptions& o, const std::atomic<int>& stop_signal, std::FILE* out, std::FILE* err) {
  auto bad = [&](const std::string& why) {
    fmt::print(err, "nxtloop compare: {}\n", why);
    return 2;
  };
  if (o.controllers.size() < 2) return bad("--controllers: expected two or more, e.g. fuzzy-pd,pid");
  if (o.controllers.size() > 8) return bad("--controllers: at most 8 in one figure");
  if (o.run.brick != "emu") return bad("compares on the emulated brick only (--brick emu): a real robot does not start "
                                       "each run from the same place");
  // Every controller is loaded before the first run: a bad file costs no run.
  std::vector<ControllerChoice> choices;
  for (const auto& spec : o.controllers) {
    auto c = choose_controller(spec, spec == "pid" ? o.pid : std::string{});
    if (!c) return bad(c.error());
    choices.push_back(std::move(*c));
  }
  if (!o.pid.empty() && std::find(o.controllers.begin(), o.controllers.end(), "pid") == o.controllers.end())
    return bad("--pid goes with a pid among --controllers");
  std::error_code ec;
  std::filesystem::create_directories(o.out_dir, ec);
  if (ec) return bad(fmt::format("--out-dir {}: {}", o.out_dir, ec.message()));
  const std::string plot = o.plot.empty() ? (std::filesystem::path{o.out_dir} / "compare.png").string() : o.plot;

  std::vector<CompareRow> table;
  std::vector<std::string> script_args;
  bool all_ok = true;
  for (std::size_t i = 0; i < choices.size(); ++i) {
    RunOptions run = o.run;
    run.experiment.controller = choices[i];
    run.csv = (std::filesystem::path{o.out_dir} / (file_stem(i, choices[i].name()) + ".csv")).string();
    run.plot.clear();
    run.progress = false;
    fmt::print(out, "run {}/{}: {} ...", i + 1, choices.size(), describe(choices[i]));
    std::fflush(out);
    RunOutcome outcome;
    const int status = run_run(run, stop_signal, out, err, &outcome);
    if (status == 2) return 2;
    if (stop_signal.load() != 0) return 128 + stop_signal.load();
    auto row = measure_run(run.experiment, outcome.rows);
    row.controller = choices[i].name();
    row.csv = run.csv;
    row.ok = status == 0;
    all_ok = all_ok && row.ok;
    fmt::print(out, " {} cycles, {}\n", outcome.rows.size(), row.ok ? "done" : "failed: " + outcome.report.failure);
    table.push_back(row);
    script_args.push_back(row.controller + "=" + row.csv);
  }
  const std::string text = format_table(o.run.experiment.kind, table);
  fmt::print(out, "\n{}", text);
  // The table as CSV, next to the runs.
  const auto table_csv = (std::filesystem::path{o.out_dir} / "compare.csv").string();
  {
    std::ofstream f{table_csv};
    f << "controller,kind,settle_s,overshoot,final_error,energy,ok,csv\n";
    for (std::size_t i = 0; i < table.size(); ++i) {
      const auto& r = table[i];
      f << fmt::format("{},{},{},{:.6g},{:.6g},{:.6g},{},{}\n", r.controller, choices[i].kind_name(),
                       std::isnan(r.settle_s) ? std::string{} : fmt::format("{:.6g}", r.settle_s), r.overshoot,
                       r.final_error, r.energy, r.ok ? 1 : 0, r.csv);
    }
    f.close();
    if (!f) {
      fmt::print(err, "nxtloop compare: cannot write {}\n", table_csv);
      return 1;
    }
  }
  fmt::print(out, "table            {}\n", table_csv);
  std::vector<std::string> args{"--out", plot, "--table", table_csv};
  args.insert(args.end(), script_args.begin(), script_args.end());
  if (const int status = run_script("plot_compare.py", args); status != 0) {
    fmt::print(err, "nxtloop compare: plotting failed ({}): is python3-matplotlib installed? (scripts/setup); the runs are in {}\n",
               status, o.out_dir);
    return 1;
  }
  fmt::print(out, "plot             {}\n", plot);
  return all_ok ? 0 : 1;
}

}  // namespace nxtloop::daemon
