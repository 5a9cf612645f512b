// SPDX-License-Identifier: GPL-3.0-or-later
#include "sim/emulated_brick.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace nxtloop::sim {

using namespace protocol;

namespace {

template <class Cmd>
ReplyTelegram make_reply(const typename Cmd::Reply& payload, Status status = Status::Success) {
  ReplyTelegram t;
  t.size = *encode_reply<Cmd>(payload, status, t.bytes);
  return t;
}

template <class Cmd>
ReplyTelegram fail(Status status) {
  return make_reply<Cmd>(typename Cmd::Reply{}, status);
}

bool contains(const std::vector<std::string>& names, std::string_view name) {
  return std::find(names.begin(), names.end(), name) != names.end();
}

// The last three bytes of the Bluetooth address, from the name: distinct bricks by name.
std::array<std::uint8_t, 3> address_tail(std::string_view name) {
  std::uint32_t h = 2166136261u;
  for (char c : name) h = (h ^ static_cast<std::uint8_t>(c)) * 16777619u;
  return {static_cast<std::uint8_t>(h >> 16), static_cast<std::uint8_t>(h >> 8), static_cast<std::uint8_t>(h)};
}

constexpr double kDegPerRad = 180.0 / std::numbers::pi;

}  // namespace

EmulatedBrick::EmulatedBrick(RobotConfig config, std::uint64_t seed)
    : config_(std::move(config)),
      rng_(seed),
      dt_s_(1.0 / config_.physics_hz),
      step_ns_(std::llround(1e9 / config_.physics_hz)),
      compass_period_ns_(std::llround(1e9 / config_.compass.refresh_hz)),
      motors_{NxtMotor{config_.motor, dt_s_}, NxtMotor{config_.motor, dt_s_}, NxtMotor{config_.motor, dt_s_}},
      battery_mv_(config_.battery_mv) {
  pose_ = {config_.x_m, config_.y_m, config_.theta_deg / kDegPerRad};
  compass_.sample(true_heading_deg(), config_.compass.noise_deg, rng_);
}

std::array<std::uint8_t, 6> EmulatedBrick::bluetooth_address() const noexcept {
  const auto tail = address_tail(config_.name);
  return {0x00, 0x16, 0x53, tail[0], tail[1], tail[2]};
}

std::string EmulatedBrick::usb_serial() const {
  std::string s;
  static constexpr char kHex[] = "0123456789ABCDEF";
  for (auto b : bluetooth_address()) s += {kHex[b >> 4], kHex[b & 15]};
  return s;
}

double EmulatedBrick::true_heading_deg() const noexcept {
  // The compass turns clockwise, the odometry frame counter-clockwise (algorithms.md C10).
  double h = config_.compass.initial_heading_deg - (pose_.theta_rad * kDegPerRad - config_.theta_deg);
  h = std::fmod(h, 360.0);
  return h < 0 ? h + 360.0 : h;
}

void EmulatedBrick::advance_to(time_point t) {
  if (!started_) {
    started_ = true;
    origin_ = t;
    return;
  }
  const std::int64_t target = (t - origin_).count();
  while (elapsed_ns_ + step_ns_ <= target) step();
}

void EmulatedBrick::step() {
  if (battery_sag_mv_per_s > 0) battery_mv_ = std::max(4000.0, battery_mv_ - battery_sag_mv_per_s * dt_s_);
  auto& left = motors_[config_.left_motor];
  auto& right = motors_[config_.right_motor];
  const double left_before = left.wheel_deg();
  const double right_before = right.wheel_deg();
  for (auto& m : motors_) m.step(battery_mv_, wheels_on_ground);
  if (wheels_on_ground) {
    // Exact-arc integration of the differential drive over one step.
    const double c = config_.wheel_radius_m;
    const double dl = (left.wheel_deg() - left_before) / kDegPerRad * c;
    const double dr = (right.wheel_deg() - right_before) / kDegPerRad * c;
    const double ds = (dl + dr) / 2.0;
    const double dth = (dr - dl) / config_.wheel_separation_m;
    if (std::abs(dth) < 1e-12) {
      pose_.x_m += ds * std::cos(pose_.theta_rad);
      pose_.y_m += ds * std::sin(pose_.theta_rad);
    } else {
      const double r = ds / dth;
      pose_.x_m += r * (std::sin(pose_.theta_rad + dth) - std::sin(pose_.theta_rad));
      pose_.y_m -= r * (std::cos(pose_.theta_rad + dth) - std::cos(pose_.theta_rad));
    }
    pose_.theta_rad += dth;
  }
  elapsed_ns_ += step_ns_;
  if (elapsed_ns_ >= next_compass_ns_) {
    compass_.sample(true_heading_deg(), config_.compass.noise_deg, rng_);
    next_compass_ns_ += compass_period_ns_;
  }
  const double now = seconds();
  for (auto& port : inputs_) {
    if (port.i2c == InputPort::I2c::Busy && now >= port.done_at_s) finish_i2c(port);
  }
  if (now - last_keepalive_s_ > config_.sleep_limit_ms / 1000.0) asleep_ = true;
}

void EmulatedBrick::finish_i2c(InputPort& port) {
  const bool is_compass_port = &port == &inputs_[config_.compass.port] && config_.compass.present;
  const bool fault = i2c_error_rate > 0 && std::uniform_real_distribution<double>{0, 1}(rng_) < i2c_error_rate;
  if (!is_compass_port || port.device != 0x02 || fault) {
    port.i2c = InputPort::I2c::Failed;  // nobody acknowledged the address: a bus error
    return;
  }
  if (port.tx_size > 2) {
    compass_.write(port.reg, std::span{port.tx}.subspan(2, port.tx_size - 2), true_heading_deg());
  }
  port.result = compass_.read(port.reg, port.rx);
  port.i2c = InputPort::I2c::Done;
}

bool EmulatedBrick::lowspeed(const InputPort& p) const {
  return p.type == SensorType::LowSpeed || p.type == SensorType::LowSpeed9V;
}

ReplyTelegram EmulatedBrick::status_reply(std::uint8_t opcode, Status status) {
  ReplyTelegram t;
  t.size = *encode_status_reply(opcode, status, t.bytes);
  return t;
}

ReplyTelegram EmulatedBrick::execute(const DecodedCommand& command) {
  ReplyTelegram reply = std::visit([this](const auto& cmd) { return handle(cmd); }, command.command);
  if (command.reply == ReplyRequest::NotWanted) reply.size = 0;
  return reply;
}

template <class Cmd>
ReplyTelegram EmulatedBrick::handle(const Cmd& cmd) {
  const double now = seconds();
  if constexpr (std::is_same_v<Cmd, StartProgram>) {
    if (!contains(config_.programs, cmd.file_name.view())) return fail<Cmd>(Status::RequestFailed);
    program_ = std::string{cmd.file_name.view()};
    return make_reply<Cmd>({});
  } else if constexpr (std::is_same_v<Cmd, StopProgram>) {
    if (program_.empty()) return fail<Cmd>(Status::NoActiveProgram);
    program_.clear();
    for (auto& box : mailboxes_) box.clear();
    return make_reply<Cmd>({});
  } else if constexpr (std::is_same_v<Cmd, PlaySoundFile>) {
    if (!contains(config_.sounds, cmd.file_name.view())) return fail<Cmd>(Status::RequestFailed);
    return make_reply<Cmd>({});
  } else if constexpr (std::is_same_v<Cmd, PlayTone>) {
    last_tone = {cmd.frequency_hz, cmd.duration_ms};
    return make_reply<Cmd>({});
  } else if constexpr (std::is_same_v<Cmd, StopSoundPlayback>) {
    last_tone = {};
    return make_reply<Cmd>({});
  } else if constexpr (std::is_same_v<Cmd, SetOutputState>) {
    if (cmd.invalid() != nullptr) return fail<Cmd>(Status::DataOutOfRange);
    if (cmd.port == kAllOutputPorts) {
      for (auto& m : motors_) m.set_output_state(cmd);
    } else {
      motors_[cmd.port].set_output_state(cmd);
    }
    return make_reply<Cmd>({});
  } else if constexpr (std::is_same_v<Cmd, GetOutputState>) {
    if (cmd.invalid() != nullptr) return fail<Cmd>(Status::DataOutOfRange);
    return make_reply<Cmd>(motors_[cmd.port].output_state(cmd.port));
  } else if constexpr (std::is_same_v<Cmd, ResetMotorPosition>) {
    if (cmd.invalid() != nullptr) return fail<Cmd>(Status::DataOutOfRange);
    motors_[cmd.port].reset_position(cmd.relative);
    return make_reply<Cmd>({});
  } else if constexpr (std::is_same_v<Cmd, SetInputMode>) {
    if (cmd.invalid() != nullptr) return fail<Cmd>(Status::DataOutOfRange);
    auto& p = inputs_[cmd.port];
    p.type = cmd.type;
    p.mode = cmd.mode;
    p.i2c = InputPort::I2c::Idle;
    p.ready_at_s = now + (lowspeed(p) ? kLowSpeedSetupSeconds : 0.0);
    return make_reply<Cmd>({});
  } else if constexpr (std::is_same_v<Cmd, GetInputValues>) {
    if (cmd.invalid() != nullptr) return fail<Cmd>(Status::DataOutOfRange);
    const auto& p = inputs_[cmd.port];
    InputValues v;
    v.port = cmd.port;
    v.type = p.type;
    v.mode = p.mode;
    v.valid = p.type != SensorType::NoSensor && now >= p.ready_at_s;
    v.raw = lowspeed(p) ? 0 : 1023;  // an analog port with nothing on it reads full scale
    v.normalized = v.raw;
    return make_reply<Cmd>(v);
  } else if constexpr (std::is_same_v<Cmd, ResetInputScaledValue>) {
    if (cmd.invalid() != nullptr) return fail<Cmd>(Status::DataOutOfRange);
    return make_reply<Cmd>({});
  } else if constexpr (std::is_same_v<Cmd, LsWrite>) {
    if (!detail::input_port_ok(cmd.port)) return fail<Cmd>(Status::DataOutOfRange);
    if (cmd.tx.size > 16 || cmd.rx_length > 16) return fail<Cmd>(Status::IllegalSize);
    auto& p = inputs_[cmd.port];
    if (!lowspeed(p) || now < p.ready_at_s || p.i2c == InputPort::I2c::Busy || cmd.tx.size == 0) {
      return fail<Cmd>(Status::ChannelNotConfigured);
    }
    p.device = cmd.tx.data[0];
    p.reg = cmd.tx.size > 1 ? cmd.tx.data[1] : 0;
    p.rx = cmd.rx_length;
    p.tx_size = cmd.tx.size;
    std::copy_n(cmd.tx.data.begin(), cmd.tx.size, p.tx.begin());
    // Address and data out, then (for a read) the address again and the data back.
    const int bytes = cmd.tx.size + (cmd.rx_length > 0 ? 1 + cmd.rx_length : 0);
    p.done_at_s = now + bytes * kI2cSecondsPerByte;
    p.i2c = InputPort::I2c::Busy;
    return make_reply<Cmd>({});
  } else if constexpr (std::is_same_v<Cmd, LsGetStatus> || std::is_same_v<Cmd, LsRead>) {
    if (!detail::input_port_ok(cmd.port)) return fail<Cmd>(Status::DataOutOfRange);
    auto& p = inputs_[cmd.port];
    if (!lowspeed(p) || now < p.ready_at_s) return fail<Cmd>(Status::ChannelNotConfigured);
    switch (p.i2c) {
      case InputPort::I2c::Busy: return fail<Cmd>(Status::PendingCommunication);
      case InputPort::I2c::Failed: p.i2c = InputPort::I2c::Idle; return fail<Cmd>(Status::BusError);
      case InputPort::I2c::Idle: return make_reply<Cmd>({});
      case InputPort::I2c::Done: break;
    }
    if constexpr (std::is_same_v<Cmd, LsGetStatus>) {
      return make_reply<Cmd>(LsStatus{p.result.size});
    } else {
      p.i2c = InputPort::I2c::Idle;
      return make_reply<Cmd>(LsData{p.result});
    }
  } else if constexpr (std::is_same_v<Cmd, GetBatteryLevel>) {
    return make_reply<Cmd>(BatteryLevel{static_cast<std::uint16_t>(std::lround(battery_mv_))});
  } else if constexpr (std::is_same_v<Cmd, KeepAlive>) {
    last_keepalive_s_ = now;
    return make_reply<Cmd>(SleepTimeLimit{config_.sleep_limit_ms});
  } else if constexpr (std::is_same_v<Cmd, GetCurrentProgramName>) {
    if (program_.empty()) return fail<Cmd>(Status::NoActiveProgram);
    return make_reply<Cmd>(ProgramName{FileName::from(program_)});
  } else if constexpr (std::is_same_v<Cmd, MessageWrite>) {
    if (cmd.inbox > 9) return fail<Cmd>(Status::IllegalMailbox);
    if (cmd.data.size == 0 || cmd.data.size > 59) return fail<Cmd>(Status::IllegalSize);
    if (program_.empty()) return fail<Cmd>(Status::NoActiveProgram);
    // The emulated program echoes every inbox i to outbox i + 10; queues hold five messages.
    auto& out = mailboxes_[cmd.inbox + 10];
    if (out.size() == 5) out.pop_front();
    out.push_back(cmd.data);
    return make_reply<Cmd>({});
  } else if constexpr (std::is_same_v<Cmd, MessageRead>) {
    if (cmd.remote_inbox > 19 || cmd.local_inbox > 9) return fail<Cmd>(Status::IllegalMailbox);
    if (program_.empty()) return fail<Cmd>(Status::NoActiveProgram);
    auto& box = mailboxes_[cmd.remote_inbox];
    if (box.empty()) return fail<Cmd>(Status::MailboxEmpty);
    Message m{cmd.local_inbox, box.front()};
    if (cmd.remove) box.pop_front();
    return make_reply<Cmd>(m);
  } else if constexpr (std::is_same_v<Cmd, GetFirmwareVersion>) {
    return make_reply<Cmd>(FirmwareVersion{124, 1, 28, 1});
  } else if constexpr (std::is_same_v<Cmd, GetDeviceInfo>) {
    DeviceInfo d;
    d.name = FixedString<15>::from(config_.name);
    const auto a = bluetooth_address();
    d.bluetooth_address = {a[0], a[1], a[2], a[3], a[4], a[5], 0x00};
    d.free_flash = config_.free_flash;
    return make_reply<Cmd>(d);
  } else {
    static_assert(sizeof(Cmd) == 0, "every command needs a handler");
  }
}

}  // namespace nxtloop::sim
