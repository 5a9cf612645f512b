// SPDX-License-Identifier: GPL-3.0-or-later
// Orientation control (the paper's Algorithm 1, corrected as control/README.md 3 says): turn in
// place to a compass heading.
//
//   e = wrap180(target - heading)               C3: in degrees, +-180 and +-360
//   r = e - e_prev (0 on the first sample)      or per second
//   u = clamp(Gu * FPD(Ge*e, Gr*r), -Pmax, Pmax)
//   left (A) = +u, right (B) = -u               C4: one sign convention, no negation
//
// e > 0 turns the robot clockwise, so the compass heading grows.
//
// The compensated law (control/README.md section 6) is the same controller fed differently,
// so that it holds under the link's delay and means the same at every rate:
//
//   r      = (e - e_prev) / (t - t_prev)         per second, from the samples' own times
//   e_pred = e + r * (t_effect - t + lead)       the error when the command acts, plus the
//                                                motor's lag
//   u      = clamp(Gu * FPD(Ge*e_pred, Gr*r), -Pmax, Pmax)
//
// A stale sample (the link brought no new reading) keeps r and predicts further from the
// last reading. Because e_pred changes sign before the robot reaches the target when it
// turns fast, the command reverses (brakes) before the target instead of after it: no
// command can carry the robot past the target within the horizon it predicts over.
#pragma once

#include <algorithm>
#include <optional>

#include "control/fuzzy_pd.hpp"
#include "control/heading.hpp"

namespace nxtloop::control {

struct OrientationParams {
  FuzzyPdParams fuzzy{360.0, 360.0, 20.0, 2.0, 0.5};  // the paper's gains
  double p_max = 100.0;
  RateUnit rate_unit = RateUnit::PerSample;
  double period_s = 0.01;
  // The compensated law:
  double lead_s = 0.05;  // predict this much past the command's effect (the motor's lag)
  double rate_filter_s = 0.02;  // time constant of the rate's low-pass filter
  // How fast the robot turns per unit of u (degrees a second), roughly: the paper's robot
  // turns 2 c / b times its wheels' speed, about 10 degrees a second per unit of power at
  // 9 V (170 rpm at 100), so 2 * 0.028 / 0.094 * 10.2 = 6.1.
  double turn_rate_per_u = 6.1;
  // No command turns the robot more than this share of the predicted error before the
  // next command replaces it...
  double max_share_per_cycle = 0.5;
  // ...plus what the wheels need to move at all (static friction, in units of u).
  double breakaway_u = 3.0;
};

// The compensated law's defaults (control/README.md section 6): the paper's Ge; a rate gain
// of 0.3 per degree a second (the paper's Gr = 2 per sample at 100 Hz would be 0.02: the
// damping now comes from the rate term, not from a fast loop); Gu = 0.3, so that u
// saturates at +-54 on the error alone, which the per-cycle limit then shapes. Chosen on
// the emulated brick over the none, usb, bt and 30 ms links at 10-100 Hz (the figures are
// in control/README.md).
inline OrientationParams compensated_orientation_params() noexcept {
  OrientationParams p;
  p.fuzzy = {360.0, 360.0, 20.0, 0.3, 0.3};
  p.rate_unit = RateUnit::PerSecond;
  return p;
}

// One heading reading and when the brick took it, on the loop's clock (seconds).
struct HeadingSample {
  double heading_deg = 0.0;
  double t_s = 0.0;
};

struct OrientationOutput {
  double error_deg = 0.0;
  double predicted_error_deg = 0.0;  // what the controller was fed (= error_deg, paper law)
  double rate = 0.0;
  double u_ctl = 0.0;  // the controller's answer, before the law's limits
  double u = 0.0;      // after them
  double power_left = 0.0;
  double power_right = 0.0;
};

template <class Controller = FuzzyPd>
class OrientationLaw {
 public:
  OrientationLaw(OrientationParams params, Controller controller) noexcept
      : p_(params), controller_(std::move(controller)) {}
  explicit OrientationLaw(OrientationParams params = {}) noexcept
    requires std::is_constructible_v<Controller, const FuzzyPdParams&>
      : p_(params), controller_(params.fuzzy) {}

  void set_target(double heading_deg) noexcept { target_ = wrap360(heading_deg); }
  double target() const noexcept { return target_; }
  void reset() noexcept {
    e_prev_.reset();
    t_prev_.reset();
    t_effect_prev_.reset();
    if constexpr (requires { controller_.reset(); }) controller_.reset();
    rate_ = 0.0;
    sample_interval_ = 0.0;
  }

  OrientationOutput step(double heading_deg) noexcept {
    OrientationOutput o;
    o.error_deg = wrap180(target_ - heading_deg);
    o.rate = e_prev_ ? error_rate(o.error_deg, *e_prev_, p_.rate_unit, p_.period_s) : 0.0;
    e_prev_ = o.error_deg;
    o.predicted_error_deg = o.error_deg;
    o.u_ctl = controller_(o.error_deg, o.rate);
    o.u = std::clamp(o.u_ctl, -p_.p_max, p_.p_max);
    o.power_left = o.u;
    o.power_right = -o.u;
    return o;
  }

  // The compensated law: `sample` is the newest reading (the same one again when the link
  // brought none this cycle), `t_effect_s` when the command computed now takes effect.
  OrientationOutput step(const HeadingSample& sample, double t_effect_s) noexcept {
    OrientationOutput o;
    o.error_deg = wrap180(target_ - sample.heading_deg);
    if (e_prev_ && t_prev_ && sample.t_s > *t_prev_) {
      // The rate of whole-degree, noisy readings, smoothed over rate_filter_s: at 100 Hz a
      // 1-degree step alone is 100 degrees a second.
      const double dt = sample.t_s - *t_prev_;
      const double raw = wrap180(o.error_deg - *e_prev_) / dt;
      rate_ += (raw - rate_) * dt / (dt + p_.rate_filter_s);
      sample_interval_ = dt;
    }
    if (!t_prev_ || sample.t_s > *t_prev_) {
      e_prev_ = o.error_deg;
      t_prev_ = sample.t_s;
    }
    o.rate = rate_;
    const double horizon = std::max(0.0, t_effect_s - sample.t_s) + p_.lead_s;
    o.predicted_error_deg = wrap180(o.error_deg + rate_ * horizon);
    // The command acts until a newer reading can correct it: about the longer of the last
    // interval between commands and the last interval between readings (when readings come
    // every other cycle, that is two cycles).
    const double commands = t_effect_prev_ ? t_effect_s - *t_effect_prev_ : p_.period_s;
    const double hold = std::clamp(std::max(commands, sample_interval_), 0.005, 0.5);
    t_effect_prev_ = t_effect_s;
    o.u_ctl = controller_(o.predicted_error_deg, o.rate);
    double u = o.u_ctl;
    if (std::signbit(u) == std::signbit(o.predicted_error_deg)) {
      // Toward the target: at most the share of the predicted error that one hold covers.
      // (A command against the motion, a brake, is never limited.)
      const double limit =
          p_.max_share_per_cycle * std::abs(o.predicted_error_deg) / (p_.turn_rate_per_u * hold) + p_.breakaway_u;
      u = std::clamp(u, -limit, limit);
    }
    o.u = std::clamp(u, -p_.p_max, p_.p_max);
    o.power_left = o.u;
    o.power_right = -o.u;
    return o;
  }
  const OrientationParams& params() const noexcept { return p_; }
  Controller& controller() noexcept { return controller_; }
  const Controller& controller() const noexcept { return controller_; }

 private:
  OrientationParams p_;
  Controller controller_;
  double target_ = 0.0;
  std::optional<double> e_prev_;
  std::optional<double> t_prev_;
  std::optional<double> t_effect_prev_;
  double rate_ = 0.0;
  double sample_interval_ = 0.0;
};

}  // namespace nxtloop::control
