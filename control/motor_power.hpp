// SPDX-License-Identifier: GPL-3.0-or-later
// What a law's command may be on its way to a motor: a power in [-100, 100] (the NXT's
// SETOUTPUTSTATE power is a signed byte of -100..100, shared/docs/nxt-protocol.md; what the
// firmware does with a byte outside it was not looked up: none is ever sent). A command
// that is not a number, or out of that range, is not a power: the loop refuses it and stops
// the robot (daemon/loop/experiment.cpp) rather than guess one. std::clamp lets NaN through,
// and std::lround of NaN or of 1e19 is undefined behaviour, so the byte itself comes from
// to_motor_power, defined for every input.
#pragma once

#include <cmath>
#include <cstdint>

namespace nxtloop::control {

inline constexpr double kMaxMotorPower = 100.0;

// A command the loop may send as it is.
inline bool is_motor_power(double p) noexcept { return std::isfinite(p) && std::abs(p) <= kMaxMotorPower; }

// The power byte for any double: rounded, clamped to [-100, 100]; +-inf to +-100; NaN to 0.
inline std::int8_t to_motor_power(double p) noexcept {
  if (std::isnan(p)) return 0;
  if (p >= kMaxMotorPower) return 100;
  if (p <= -kMaxMotorPower) return -100;
  return static_cast<std::int8_t>(std::lround(p));
}

}  // namespace nxtloop::control
