// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/service/robot_json.hpp"

#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <functional>

#include "sim/fault_plan.hpp"

namespace nxtloop::daemon {

using nlohmann::json;

namespace {
json number_or_null(double v) { return std::isnan(v) ? json(nullptr) : json(v); }
}  // namespace

json telemetry_json(const TelemetryRow& r, RobotState state) {
  return {{"cycle", r.cycle},
          {"t_s", r.t_s},
          {"heading_deg", number_or_null(r.heading_deg)},
          {"target_deg", number_or_null(r.target_deg)},
          {"error_deg", number_or_null(r.error_deg)},
          {"rate", number_or_null(r.rate)},
          {"u", number_or_null(r.u)},
          {"power_a", r.power_a},
          {"power_b", r.power_b},
          {"x_m", number_or_null(r.x_m)},
          {"y_m", number_or_null(r.y_m)},
          {"theta_deg", number_or_null(r.theta_deg)},
          {"distance_m", number_or_null(r.distance_m)},
          {"late_ms", r.late_ms},
          {"deadline_s", r.deadline_s},
          {"skipped", r.skipped},
          {"fresh", r.fresh < 0 ? json(nullptr) : json(r.fresh == 1)},
          {"replies", r.replies},
          {"unix_s", r.unix_s},
          {"state", to_string(state)}};
}

// An emulated brick's fault campaign so far, on the robot's clock (seconds since it was made).
json campaign_json(const ClassroomRobot& r) {
  const auto* c = r.fault_campaign();
  if (c == nullptr) return nullptr;
  const auto origin = r.created();
  const auto since = [&](auto t) { return std::chrono::duration<double>(t - origin).count(); };
  json episodes = json::array();
  for (const auto& e : c->begun(protocol::SteadyClock{}.now())) {
    episodes.push_back({{"kind", sim::to_string(e.episode.kind)}, {"begin_s", since(e.episode.begin)},
                        {"end_s", since(e.episode.end)}, {"magnitude", e.episode.magnitude}, {"applied", e.applied}});
  }
  return {{"clock_s", since(std::chrono::steady_clock::now())}, {"episodes", episodes}};
}

// What the robot's control surface depends on: the controller (a file by its text), and the
// fuzzy PD's or the PID's parameters, which the experiment's law sets.
std::string surface_key(const ClassroomRobot::Snapshot& snap) {
  const auto& cfg = snap.settings.config;
  const auto kind = snap.experiment == std::string{"path"} ? ExperimentKind::Path : ExperimentKind::Orientation;
  const auto fuzzy = law_fuzzy_params(cfg, kind);
  const auto& c = cfg.controller;
  const std::string key = fmt::format("{}|{}|{:x}|{}|{:.17g},{:.17g},{:.17g},{:.17g}|{}", c.kind_name(), c.spec, c.text_hash,
                                      c.pid ? fmt::format("{},{},{}", (*c.pid)[0], (*c.pid)[1], (*c.pid)[2]) : "",
                                      fuzzy.L, fuzzy.Ge, fuzzy.Gr, fuzzy.Gu, snap.experiment);
  return fmt::format("{:016x}", std::hash<std::string>{}(key));
}

json robot_json(const ClassroomRobot::Snapshot& s, RobotMetrics& m) {
  const auto& cfg = s.settings.config;
  const auto& gains = s.experiment == std::string{"path"} ? cfg.path.fuzzy : cfg.orientation.fuzzy;
  json waypoints = json::array();
  for (const auto& w : cfg.waypoints) waypoints.push_back({w.x(), w.y()});
  return {{"name", s.name},
          {"brick", s.brick},
          {"state", to_string(s.state)},
          {"experiment", s.experiment},
          {"target_deg", cfg.target_deg},
          {"waypoints", waypoints},
          {"gains", {{"ge", gains.Ge}, {"gr", gains.Gr}, {"gu", gains.Gu}, {"L", gains.L}}},
          {"rate_hz", cfg.rate_hz},  // the rate in use (with rate_auto, the one the probe chose)
          {"rate_auto", cfg.rate_auto},
          {"law", cfg.law == ControlLaw::Paper ? "paper" : "compensated"},
          {"controller", {{"name", cfg.controller.name()}, {"kind", cfg.controller.kind_name()},
                          {"description", describe(cfg.controller)},
                          {"surface", fmt::format("/api/robots/{}/surface.png?v={}", s.name, surface_key(s))}}},
          {"mode", link_mode_name(cfg.mode)},
          {"mode_note", s.mode_note},
          {"battery_mv", s.battery_mv},
          {"telemetry", s.latest ? telemetry_json(*s.latest, s.state) : json(nullptr)},
          {"last_error", s.last_error},
          {"csv", s.csv},
          {"csv_ok", s.csv_error.empty()},
          {"counters", {{"cycles", m.cycles.load()}, {"late_cycles", m.late_cycles.load()},
                        {"stale_samples", m.stale_samples.load()}, {"lost_replies", m.lost_replies.load()},
                        {"link_errors", m.link_errors.load()}, {"reconnects", m.reconnects.load()},
                        {"faulted_runs", m.faulted_runs.load()},
                        {"refused_outputs", m.refused_outputs.load()}}},
          {"csv_error", s.csv_error}};
}

}  // namespace nxtloop::daemon
