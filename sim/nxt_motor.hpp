// SPDX-License-Identifier: GPL-3.0-or-later
// One NXT servo motor as the firmware and the hardware present it: power to speed with a
// first-order lag, speed scaled by the battery, static friction under load, brake versus
// coast, speed regulation, the tacho limit, whole-degree encoder counters and gear backlash.
#pragma once

#include <cstdint>

#include "protocol/commands.hpp"
#include "sim/robot_config.hpp"

namespace nxtloop::sim {

class NxtMotor {
 public:
  NxtMotor(const MotorConfig& config, double dt_s);

  // SETOUTPUTSTATE: a new command; a new tacho limit resets the tacho count.
  void set_output_state(const protocol::SetOutputState& command);
  // RESETMOTORPOSITION: relative resets the block tacho count, absolute the rotation count.
  void reset_position(bool relative);
  protocol::OutputState output_state(std::uint8_t port) const;

  // One physics step of the configured dt. loaded: the wheel bears the robot (static
  // friction applies).
  void step(double battery_mv, bool loaded);

  double shaft_deg() const noexcept { return shaft_deg_; }
  double wheel_deg() const noexcept { return wheel_deg_; }
  double speed_deg_s() const noexcept { return speed_deg_s_; }
  std::int32_t encoder() const noexcept;

 private:
  MotorConfig config_;
  double dt_s_;
  double alpha_run_, alpha_brake_, alpha_coast_;  // 1 - exp(-dt/tau), precomputed
  protocol::SetOutputState command_{};
  double speed_deg_s_ = 0.0;
  double shaft_deg_ = 0.0;
  double wheel_deg_ = 0.0;
  std::int32_t tacho_zero_ = 0, block_zero_ = 0, rotation_zero_ = 0;
};

}  // namespace nxtloop::sim
