// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/service/robot_commands.hpp"

#include <fmt/format.h>

#include <Eigen/Core>
#include <array>
#include <cctype>
#include <cmath>
#include <optional>
#include <vector>

#include "control/gain_limits.hpp"
#include "daemon/loop/controller_choice.hpp"

namespace nxtloop::daemon {
namespace {

using nlohmann::json;

CommandAnswer bad(std::string why) { return {400, std::move(why), {}}; }
CommandAnswer done(json body = {{"ok", true}}) { return {200, {}, std::move(body)}; }

// A finite number at key in [lo, hi], or why not. JSON has no NaN or infinity, but a number
// too large for a double ("1e309") parses to infinity: refused here.
std::optional<std::string> finite(const json& body, const char* key, double& out, double lo, double hi) {
  if (!body.contains(key)) return fmt::format("missing \"{}\"", key);
  const auto& v = body[key];
  if (!v.is_number()) return fmt::format("\"{}\" must be a number", key);
  out = v.get<double>();
  if (!std::isfinite(out) || out < lo || out > hi) return fmt::format("\"{}\" must be in [{}, {}]", key, lo, hi);
  return std::nullopt;
}

std::string string_at(const json& body, const char* key) {
  return body.contains(key) && body[key].is_string() ? body[key].get<std::string>() : std::string{};
}

CommandAnswer setpoint(ClassroomRobot& r, const json& body) {
  if (body.contains("target_deg") == body.contains("waypoints")) return bad("give either \"target_deg\" or \"waypoints\"");
  if (body.contains("target_deg")) {
    double t = 0;
    if (auto why = finite(body, "target_deg", t, 0, 360)) return bad(*why);
    r.set_target(t);
    return done();
  }
  const auto& w = body["waypoints"];
  if (!w.is_array() || w.empty() || w.size() > 100) return bad("\"waypoints\" is [[x, y], ...], 1 to 100 of them");
  std::vector<Eigen::Vector2d> points;
  for (const auto& p : w) {
    if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number()) {
      return bad("a waypoint is [x, y] in metres");
    }
    const double x = p[0].get<double>(), y = p[1].get<double>();
    if (!std::isfinite(x) || !std::isfinite(y) || std::abs(x) > 100 || std::abs(y) > 100) {
      return bad("waypoints are within 100 m");
    }
    points.emplace_back(x, y);
  }
  r.set_waypoints(std::move(points));
  return done();
}

CommandAnswer gains(ClassroomRobot& r, const json& body) {
  double ge = 0, gr = 0, gu = 0;
  for (auto [key, out] : {std::pair{"ge", &ge}, std::pair{"gr", &gr}, std::pair{"gu", &gu}}) {
    if (auto why = finite(body, key, *out, -1e6, 1e6)) return bad(*why);
  }
  // In the robot's law's units, within its ranges (control/gain_limits.hpp).
  const auto unit = r.snapshot().settings.config.law == ControlLaw::Compensated ? control::RateUnit::PerSecond
                                                                                : control::RateUnit::PerSample;
  if (auto why = control::check_fuzzy_gains(unit, ge, gr, gu)) return bad(*why);
  r.set_gains(ge, gr, gu);
  return done();
}

// The same checks as --controller, the same one-line errors; the service reads no file.
CommandAnswer controller(ClassroomRobot& r, const json& body) {
  const auto kind = string_at(body, "kind");
  Result<ControllerChoice, std::string> choice = std::string{};
  if (kind == "fuzzy-pd") {
    choice = choose_controller("fuzzy-pd");
  } else if (kind == "pid") {
    std::optional<std::array<double, 3>> pid;
    if (body.contains("pid")) {
      const auto& g = body["pid"];
      if (!g.is_array() || g.size() != 3 || !g[0].is_number() || !g[1].is_number() || !g[2].is_number()) {
        return bad("\"pid\" is [KP, KI, KD], three numbers");
      }
      pid = std::array<double, 3>{g[0].get<double>(), g[1].get<double>(), g[2].get<double>()};
    }
    choice = choose_controller("pid", pid);
  } else if (kind == "fll" || kind == "fis") {
    if (!body.contains("text") || !body["text"].is_string()) return bad("\"text\" is the file's text");
    const auto name = body.contains("name") ? string_at(body, "name") : "controller." + kind;
    std::string tail = name.size() >= 4 ? name.substr(name.size() - 4) : std::string{};
    for (auto& ch : tail) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
    if (tail != "." + kind) return bad(fmt::format("\"name\" ends .{} (kind {})", kind, kind));
    choice = controller_from_text(name, body["text"].get<std::string>());
  } else {
    return bad("\"kind\" is fuzzy-pd, pid, fll or fis");
  }
  if (!choice) return bad(choice.error());
  r.set_controller(std::move(*choice));
  return done();
}

}  // namespace

json stop_answer(const ClassroomRobot::Stopped& stopped) {
  return {{"ok", true}, {"state", to_string(stopped.state)}, {"motors_stopped", stopped.motors_stopped}};
}

CommandAnswer run_robot_command(ClassroomRobot& r, std::string_view verb, const json& body) {
  if (verb == "start") {
    r.start();
    return done();
  }
  if (verb == "stop") {
    // Answered when the run has ended and the brick has confirmed the motors stopped (or
    // after a second: a robot that does not answer is in "state" and "last_error").
    return done(stop_answer(r.stop_and_wait(std::chrono::seconds{1})));
  }
  if (!body.is_object()) return bad("the body must be a JSON object");
  if (verb == "setpoint") return setpoint(r, body);
  if (verb == "gains") return gains(r, body);
  if (verb == "controller") return controller(r, body);
  return {404, fmt::format("no command \"{}\": setpoint, gains, controller, start or stop", verb), {}};
}

}  // namespace nxtloop::daemon
