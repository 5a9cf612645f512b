// SPDX-License-Identifier: GPL-3.0-or-later
// The gains a run accepts, per controller and per law (control/README.md section 7, "Gain
// ranges"): the fuzzy PD's Ge, Gr, Gu and the PID's KP, KI, KD. A gain outside its range is
// refused with one line naming it, its value and its range, wherever gains come in (the
// command line's --gains and --pid, the classroom's configuration and its API).
//
// Every range is closed and finite, so NaN, the infinities, subnormals (5e-324) and huge
// values (1e308, whose products overflow to infinity and put NaN on a motor) are all outside.
// Negative gains are refused too: the laws' signs are fixed (e = wrap180(theta_ref - theta),
// motor A = +u, motor B = -u; control/README.md section 3, C4), so a negative Ge, Gu or KP
// turns the feedback positive and drives the robot away from its target, and a negative Gr,
// KI or KD pushes with the motion instead of braking it; a robot wired the other way is set
// right in its ports, not in its gains.
#pragma once

#include <fmt/format.h>

#include <optional>
#include <string>
#include <string_view>

#include "control/heading.hpp"

namespace nxtloop::control {

// [lo, hi], and 0 too when `zero` (a term switched off).
struct GainRange {
  double lo = 0;
  double hi = 0;
  bool zero = false;

  constexpr bool holds(double v) const noexcept { return (zero && v == 0) || (v >= lo && v <= hi); }
  // "0.01 to 1000", "0, or 1e-06 to 10".
  std::string text() const { return fmt::format("{}{} to {}", zero ? "0, or " : "", lo, hi); }
};

// The fuzzy PD's gains (control/README.md sections 1 and 6). Ge scales the error (degrees)
// and Gr the rate into the universe [-L, L]; Gu scales the answer. The defaults lie well
// inside: orientation 20, 2, 0.5 (paper) and 20, 0.3, 0.3 (compensated); path 4.7, 0.025,
// 1.01 (paper) and 4.7, 0.00025, 1.01 (compensated).
struct FuzzyGainRanges {
  static constexpr GainRange kGe{0.01, 1000, false};
  // Per degree a sample: the paper's law (RateUnit::PerSample).
  static constexpr GainRange kGrPerSample{1e-6, 1000, true};
  // Per degree a second: the compensated law (RateUnit::PerSecond).
  static constexpr GainRange kGrPerSecond{1e-6, 10, true};
  static constexpr GainRange kGu{0.001, 100, false};

  static constexpr const GainRange& gr(RateUnit unit) noexcept {
    return unit == RateUnit::PerSample ? kGrPerSample : kGrPerSecond;
  }
};

// The PID's gains, in the law's units (control/README.md section 7). Its command is clamped
// to the law's limit afterwards, so a large finite gain is safe.
struct PidGainRanges {
  static constexpr GainRange kGain{1e-6, 1000, true};  // each of KP, KI, KD
};

namespace gain_limits_detail {
inline std::optional<std::string> outside(std::string_view name, double v, const GainRange& range,
                                          std::string_view unit = {}) {
  if (range.holds(v)) return std::nullopt;
  return fmt::format("{} = {} is outside its range: expected {}{}", name, v, range.text(), unit);
}
}  // namespace gain_limits_detail

// The fuzzy PD's gains under the law whose rate is in `unit`; nullopt when all three hold,
// else one line: "Gr = 50 is outside its range: expected 0, or 1e-06 to 10 (per degree a
// second, the compensated law)".
inline std::optional<std::string> check_fuzzy_gains(RateUnit unit, double ge, double gr, double gu) {
  using gain_limits_detail::outside;
  if (auto why = outside("Ge", ge, FuzzyGainRanges::kGe)) return why;
  if (auto why = outside("Gr", gr, FuzzyGainRanges::gr(unit),
                         unit == RateUnit::PerSample ? " (per degree a sample, the paper's law)"
                                                     : " (per degree a second, the compensated law)")) {
    return why;
  }
  return outside("Gu", gu, FuzzyGainRanges::kGu);
}

// The PID's gains; nullopt when all three hold, else one line: "KP = 1e+308 is outside its
// range: expected 0, or 1e-06 to 1000".
inline std::optional<std::string> check_pid_gains(double kp, double ki, double kd) {
  using gain_limits_detail::outside;
  if (auto why = outside("KP", kp, PidGainRanges::kGain)) return why;
  if (auto why = outside("KI", ki, PidGainRanges::kGain)) return why;
  return outside("KD", kd, PidGainRanges::kGain);
}

}  // namespace nxtloop::control
