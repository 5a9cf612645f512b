// SPDX-License-Identifier: GPL-3.0-or-later
// A linear PD/PID with the fuzzy PD's interface (error and rate in, command out), for
// comparison runs. The control laws pass the rate of the measurement, negated, when
// derivative on measurement is wanted (no kick on a setpoint change). The integral stops
// growing while the output is saturated in the direction it would push (anti-windup by
// conditional integration), and the output is clamped.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

namespace nxtloop::control {

struct PidParams {
  double kp = 1.0;
  double ki = 0.0;  // per sample of integrated error
  double kd = 0.0;
  double out_min = -100.0;
  double out_max = 100.0;
};

class LinearPid {
 public:
  explicit LinearPid(PidParams params = {}) noexcept : p_(params) {}

  double operator()(double e, double r) noexcept {
    if (std::isnan(e) || std::isnan(r)) return std::numeric_limits<double>::quiet_NaN();
    const double unclamped = p_.kp * e + p_.ki * (integral_ + e) + p_.kd * r;
    const bool pushing_out = (unclamped > p_.out_max && e > 0) || (unclamped < p_.out_min && e < 0);
    if (!pushing_out) integral_ += e;
    return std::clamp(p_.kp * e + p_.ki * integral_ + p_.kd * r, p_.out_min, p_.out_max);
  }
  void reset() noexcept { integral_ = 0.0; }
  double integral() const noexcept { return integral_; }
  const PidParams& params() const noexcept { return p_; }

 private:
  PidParams p_;
  double integral_ = 0.0;
};

}  // namespace nxtloop::control
