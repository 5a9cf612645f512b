// SPDX-License-Identifier: GPL-3.0-or-later
// The emulated NXT: three motors driving a differential-drive robot, four input ports (the
// HiTechnic compass on one of them), battery, sleep timer, sound, programs and mailboxes.
// It executes decoded direct commands at a given time and answers as firmware 1.28 does;
// the physics advances only when time is given to it, at a fixed step.
#pragma once

#include <array>
#include <cstdint>
#include <deque>
#include <random>
#include <string>

#include "protocol/clock.hpp"
#include "protocol/codec.hpp"
#include "sim/hitechnic_compass_model.hpp"
#include "sim/nxt_motor.hpp"
#include "sim/robot_config.hpp"

namespace nxtloop::sim {

struct Pose {
  double x_m = 0.0;
  double y_m = 0.0;
  double theta_rad = 0.0;  // counter-clockwise from the x axis
};

// A reply as the brick sends it; size 0 means no reply.
struct ReplyTelegram {
  std::array<std::uint8_t, protocol::kMaxTelegramSize> bytes{};
  std::size_t size = 0;
  std::span<const std::uint8_t> view() const { return {bytes.data(), size}; }
};

// The timing of an I2C transaction: the bus moves about one byte a millisecond.
inline constexpr double kI2cSecondsPerByte = 0.001;
// What the firmware needs to set a low-speed port up after SETINPUTMODE.
inline constexpr double kLowSpeedSetupSeconds = 0.02;

class EmulatedBrick {
 public:
  using time_point = protocol::Clock::time_point;

  EmulatedBrick(RobotConfig config, std::uint64_t seed);

  // Advances the physics to t (the first call sets the brick's time origin).
  void advance_to(time_point t);
  // Executes one decoded command at the brick's current time.
  ReplyTelegram execute(const protocol::DecodedCommand& command);
  // A reply for a telegram the firmware could not make sense of.
  static ReplyTelegram status_reply(std::uint8_t opcode, protocol::Status status);

  // ---- state, for tests, telemetry and fault injection ----
  const RobotConfig& config() const noexcept { return config_; }
  const Pose& pose() const noexcept { return pose_; }
  void set_pose(const Pose& p) noexcept { pose_ = p; }
  const NxtMotor& motor(std::uint8_t port) const { return motors_.at(port); }
  double true_heading_deg() const noexcept;  // the compass frame: clockwise from north
  // 00:16:53 and three bytes from the name; in hex it is also the brick's USB serial number.
  std::array<std::uint8_t, 6> bluetooth_address() const noexcept;
  std::string usb_serial() const;
  double seconds() const noexcept { return static_cast<double>(elapsed_ns_) * 1e-9; }
  double battery_mv() const noexcept { return battery_mv_; }
  void set_battery_mv(double mv) noexcept { battery_mv_ = mv; }
  bool asleep() const noexcept { return asleep_; }
  bool wheels_on_ground = true;        // false: the robot is lifted, wheels turn freely
  double i2c_error_rate = 0.0;         // fault injection: share of I2C transactions failing
  double battery_sag_mv_per_s = 0.0;   // fault injection
  struct Tone {
    std::uint16_t frequency_hz = 0;
    std::uint16_t duration_ms = 0;
  } last_tone;

 private:
  struct InputPort {
    protocol::SensorType type = protocol::SensorType::NoSensor;
    std::uint8_t mode = 0;
    double ready_at_s = 0.0;  // low-speed set-up done
    enum class I2c { Idle, Busy, Done, Failed } i2c = I2c::Idle;
    double done_at_s = 0.0;
    std::uint8_t device = 0, reg = 0, rx = 0;
    std::array<std::uint8_t, 16> tx{};
    std::uint8_t tx_size = 0;
    protocol::ByteBuffer<16> result;
  };

  void step();
  void finish_i2c(InputPort& port);
  bool lowspeed(const InputPort& p) const;
  template <class Cmd>
  ReplyTelegram handle(const Cmd& cmd);

  RobotConfig config_;
  std::mt19937_64 rng_;
  double dt_s_;
  std::int64_t step_ns_;
  bool started_ = false;
  time_point origin_{};
  std::int64_t elapsed_ns_ = 0;
  std::int64_t next_compass_ns_ = 0;
  std::int64_t compass_period_ns_;
  std::array<NxtMotor, 3> motors_;
  std::array<InputPort, 4> inputs_{};
  HiTechnicCompassModel compass_;
  Pose pose_;
  double battery_mv_;
  double last_keepalive_s_ = 0.0;
  bool asleep_ = false;
  std::string program_;  // empty: none running
  std::array<std::deque<protocol::ByteBuffer<59>>, 20> mailboxes_{};
};

}  // namespace nxtloop::sim
