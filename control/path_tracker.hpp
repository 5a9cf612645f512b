// SPDX-License-Identifier: GPL-3.0-or-later
// Path tracking (the paper's Algorithm 3, corrected as control/README.md 4 says): drive through
// a list of waypoints.
//
//   theta_ref = atan2(ye, xe)                   C7: atan2, not atan(ye/xe)
//   e = wrap180(deg(theta_ref - theta)), r = e - e_prev
//   w = clamp(Gu * FPD(Ge*e, Gr*r), -L, L)      C8: the clamp is at -L, not "u < L"
//   v = min(Kp * Rd, v_max)
//   wheel speeds, then Pmax * soft(.)           C9: soft on the magnitude, sign kept
//
// The next waypoint is taken when the distance falls under the tolerance; at the last one
// the tracker reports finished and commands zero power.
#pragma once

#include <Eigen/Core>

#include <optional>
#include <span>
#include <vector>

#include "control/drive_mixing.hpp"
#include "control/fuzzy_pd.hpp"
#include "control/odometry.hpp"

namespace nxtloop::control {

struct PathParams {
  FuzzyPdParams fuzzy{360.0, 360.0, 4.7, 0.025, 1.01};  // the paper's gains
  double kp = 0.25;            // linear gain, 1/s
  double v_max_m_s = 0.15;     // speed cap
  double tolerance_m = 0.03;   // arrival
  double wheel_radius_m = 0.028;
  double wheel_separation_m = 0.094;
  MixingParams mixing;
  RateUnit rate_unit = RateUnit::PerSample;
  double period_s = 0.01;
};

struct PathOutput {
  std::size_t waypoint = 0;  // index of the waypoint aimed at
  Eigen::Vector2d target{0, 0};
  double distance_m = 0.0;
  double error_deg = 0.0;
  double rate = 0.0;
  double u_ctl = 0.0;  // the controller's answer, before the clamp to +-L
  double w_deg_s = 0.0;
  double v_m_s = 0.0;
  WheelSpeeds wheels;
  double power_left = 0.0;
  double power_right = 0.0;
  bool finished = false;
};

template <class Controller = FuzzyPd>
class PathTracker {
 public:
  PathTracker(PathParams params, Controller controller) : p_(params), controller_(std::move(controller)) {}
  explicit PathTracker(PathParams params = {})
    requires std::is_constructible_v<Controller, const FuzzyPdParams&>
      : p_(params), controller_(params.fuzzy) {}

  void set_waypoints(std::span<const Eigen::Vector2d> waypoints) {
    waypoints_.assign(waypoints.begin(), waypoints.end());
    next_ = 0;
    e_prev_.reset();
  }
  const std::vector<Eigen::Vector2d>& waypoints() const noexcept { return waypoints_; }
  bool finished() const noexcept { return next_ >= waypoints_.size(); }

  PathOutput step(const Pose& pose) noexcept {
    PathOutput o;
    // Waypoints already reached are passed in the same step.
    while (!finished()) {
      o.target = waypoints_[next_];
      o.distance_m = (o.target - Eigen::Vector2d{pose.x_m, pose.y_m}).norm();
      if (o.distance_m >= p_.tolerance_m) break;
      ++next_;
      e_prev_.reset();
      if constexpr (requires { controller_.reset(); }) controller_.reset();  // a PID's integral
    }
    o.waypoint = next_;
    if (finished()) {
      o.finished = true;
      return o;
    }
    const Eigen::Vector2d d = o.target - Eigen::Vector2d{pose.x_m, pose.y_m};
    o.error_deg = wrap180(rad_to_deg(std::atan2(d.y(), d.x()) - pose.theta_rad));
    o.rate = e_prev_ ? error_rate(o.error_deg, *e_prev_, p_.rate_unit, p_.period_s) : 0.0;
    e_prev_ = o.error_deg;
    o.u_ctl = controller_(o.error_deg, o.rate);
    o.w_deg_s = std::clamp(o.u_ctl, -p_.fuzzy.L, p_.fuzzy.L);
    o.v_m_s = std::min(p_.kp * o.distance_m, p_.v_max_m_s);
    o.wheels = wheel_speeds(o.v_m_s, o.w_deg_s, p_.wheel_radius_m, p_.wheel_separation_m);
    o.power_left = wheel_power(o.wheels.left_rad_s, p_.mixing);
    o.power_right = wheel_power(o.wheels.right_rad_s, p_.mixing);
    return o;
  }
  const PathParams& params() const noexcept { return p_; }
  Controller& controller() noexcept { return controller_; }
  const Controller& controller() const noexcept { return controller_; }

 private:
  PathParams p_;
  Controller controller_;
  std::vector<Eigen::Vector2d> waypoints_;
  std::size_t next_ = 0;
  std::optional<double> e_prev_;
};

}  // namespace nxtloop::control
