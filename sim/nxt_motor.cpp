// SPDX-License-Identifier: GPL-3.0-or-later
#include "sim/nxt_motor.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>

namespace nxtloop::sim {
namespace {
constexpr double kNominalMv = 9000.0;
double rpm_to_deg_s(double rpm) { return rpm * 6.0; }
double alpha(double dt, double tau) { return 1.0 - std::exp(-dt / tau); }
}  // namespace

NxtMotor::NxtMotor(const MotorConfig& config, double dt_s)
    : config_(config),
      dt_s_(dt_s),
      alpha_run_(alpha(dt_s, config.time_constant_s)),
      alpha_brake_(alpha(dt_s, config.brake_time_constant_s)),
      alpha_coast_(alpha(dt_s, config.coast_time_constant_s)) {}

std::int32_t NxtMotor::encoder() const noexcept {
  return static_cast<std::int32_t>(std::floor(shaft_deg_));
}

void NxtMotor::set_output_state(const protocol::SetOutputState& command) {
  command_ = command;
  tacho_zero_ = encoder();
}

void NxtMotor::reset_position(bool relative) {
  (relative ? block_zero_ : rotation_zero_) = encoder();
}

protocol::OutputState NxtMotor::output_state(std::uint8_t port) const {
  const auto e = encoder();
  return {port,
          command_.power,
          command_.mode,
          command_.regulation,
          command_.turn_ratio,
          command_.run_state,
          command_.tacho_limit,
          e - tacho_zero_,
          e - block_zero_,
          e - rotation_zero_};
}

void NxtMotor::step(double battery_mv, bool loaded) {
  using namespace protocol;
  const bool on = (command_.mode & output_mode::kMotorOn) != 0;
  const bool brake = (command_.mode & output_mode::kBrake) != 0;
  const bool regulated =
      (command_.mode & output_mode::kRegulated) != 0 && command_.regulation != RegulationMode::Idle;
  const bool running = on && command_.run_state != RunState::Idle;
  const double max_deg_s = rpm_to_deg_s(config_.no_load_rpm_at_9v) * battery_mv / kNominalMv;
  const double p = running ? static_cast<double>(command_.power) : 0.0;

  double target = 0.0;
  double a = alpha_coast_;
  if (running && p != 0.0) {
    a = alpha_run_;
    if (regulated) {
      // The firmware holds the speed whatever the battery and the load, up to what the
      // battery can give.
      target = std::clamp(p / 100.0 * rpm_to_deg_s(config_.regulated_full_rpm), -max_deg_s, max_deg_s);
    } else {
      const double f = loaded ? config_.static_friction_power : 0.0;
      const double excess = std::max(0.0, std::abs(p) - f) / (100.0 - f);
      target = std::copysign(excess * max_deg_s, p);
      if (excess == 0.0 && brake) a = alpha_brake_;
    }
  } else if (on && brake) {
    a = alpha_brake_;  // MOTORON | BRAKE at power 0: the driver shorts the windings
  }
  speed_deg_s_ += (target - speed_deg_s_) * a;
  shaft_deg_ += speed_deg_s_ * dt_s_;

  const double half = config_.backlash_deg / 2.0;
  const double play = shaft_deg_ - wheel_deg_;
  if (play > half) wheel_deg_ = shaft_deg_ - half;
  if (play < -half) wheel_deg_ = shaft_deg_ + half;

  if (running && command_.tacho_limit != 0 &&
      static_cast<std::uint32_t>(std::abs(encoder() - tacho_zero_)) >= command_.tacho_limit) {
    // Limit reached: the firmware ends the run; BRAKE decides how the motor stops.
    command_.run_state = RunState::Idle;
    command_.power = 0;
  }
}

}  // namespace nxtloop::sim
