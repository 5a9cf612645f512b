// SPDX-License-Identifier: GPL-3.0-or-later
// The emulated NXT: three motors driving a differential-drive robot, four input ports (the
// HiTechnic compass on one of them), battery, sleep timer, sound, programs and mailboxes.
// It executes decoded direct commands at a given time and answers as the LEGO firmware does
// (the v1.29 source, dlech/nxt-firmware AT91SAM7S256/Source/, c_cmd.c
// cCmdHandleRemoteCommands; it reports version 1.28, whose direct commands are the same);
// the physics advances only when time is given to it, at a fixed step. sim/README.md lists
// where it deliberately differs.
#pragma once

#include <array>
#include <cstdint>
#include <deque>
#include <optional>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "protocol/clock.hpp"
#include "protocol/codec.hpp"
#include "sim/file_store.hpp"
#include "sim/helper_model.hpp"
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

// The timing of an I2C transaction: the bus moves about one byte a millisecond (0.77 ms a
// byte on the wire and the 1-ms state ticks of c_lowspeed.c).
inline constexpr double kI2cSecondsPerByte = 0.001;
// A sensor type change keeps InvalidData set for 20 input ticks of 1 ms (c_input.c, its
// type-change timer); setting the same type again about one tick.
inline constexpr double kSensorTypeChangeSeconds = 0.02;
inline constexpr double kSensorSameTypeSeconds = 0.001;
// How long the UI shows a stopped program's end screen (c_ui.h DISPLAY_SHOW_TIME).
inline constexpr double kEndScreenSeconds = 1.5;
// The placeholder files made for RobotConfig::programs and ::sounds.
inline constexpr std::size_t kPlaceholderProgramBytes = 1024;
inline constexpr std::size_t kPlaceholderSoundBytes = 2048;

// Where a running program's Bluetooth output goes (BluetoothWrite on connection 0, the
// master's): the server of an endpoint that is a Bluetooth stream with a host on it. The
// brick calls it when the program writes a telegram; the server decides when it arrives.
class ProgramStream {
 public:
  virtual ~ProgramStream() = default;
  // A telegram the program wrote at brick time `written`.
  virtual void program_output(std::span<const std::uint8_t> telegram,
                              protocol::Clock::time_point written) = 0;
};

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

  // The program lifecycle of c_ui.c and c_cmd.c: STARTPROGRAM asks the UI to run a file
  // (Loading), the VM then runs it (Running); STOPPROGRAM aborts it and the UI shows its
  // end screen for DISPLAY_SHOW_TIME (EndScreen) before taking a new start.
  enum class ProgramState { None, Loading, Running, EndScreen };
  ProgramState program_state() const noexcept { return program_state_; }
  // The number of times cCmdResetDevices has run (program starts and stops), for tests.
  std::uint32_t device_resets() const noexcept { return device_resets_; }
  // How far the brick's time has been advanced (its origin before the first advance_to).
  time_point now() const noexcept { return origin_ + std::chrono::nanoseconds{elapsed_ns_}; }
  // The physics step: the brick (and its program) acts only at these instants.
  std::chrono::nanoseconds step_duration() const noexcept { return std::chrono::nanoseconds{step_ns_}; }

  // ---- files (the loader's user flash, sim/file_store.hpp) ----
  // Puts a whole file on the brick, as a finished upload would, replacing one of the same
  // name: for tests and nxtemu --file. IllegalFileName (1-19 characters), NoMoreFiles or
  // NoSpace when it cannot.
  protocol::Status store_file(std::string_view name, std::vector<std::uint8_t> bytes);
  // A copy of a file's bytes by its exact name (case-insensitive); nullopt when there is none.
  std::optional<std::vector<std::uint8_t>> file(std::string_view name) const;
  const FileStore& files() const noexcept { return files_; }

  // ---- the running program ----
  // What the running program is: the emulator's echo program, or the model of the helper
  // (a file holding HelperModel::kSignature); None when no program runs.
  enum class ProgramKind { None, Echo, Helper };
  ProgramKind program_kind() const noexcept { return program_kind_; }
  const HelperModel& helper() const noexcept { return helper_; }
  // The program's Bluetooth stream: a host is on it (stream non-null), and a telegram
  // written within busy_ms of the last one sent finds the stream busy (BluetoothStatus
  // not NO_ERR) and is not sent. Without a stream, BluetoothWrite fails every time.
  void attach_stream(ProgramStream* stream, double busy_ms) noexcept {
    stream_ = stream;
    stream_busy_ns_ = static_cast<std::int64_t>(busy_ms * 1e6);
  }
  // True once after a program that wrote to the Bluetooth stream ended: the firmware then
  // puts the BlueCore back in command mode, which closes the stream to the PC (c_cmd.c
  // cCmdCtrl, VM_RESET2: SETCMDMODE when DirtyComm, "close any open streams").
  bool take_stream_closed() noexcept {
    const bool closed = stream_closed_;
    stream_closed_ = false;
    return closed;
  }

 private:
  // One input port and its low-speed channel (c_input.c, c_lowspeed.c, c_cmd.c cCmdLS*).
  struct InputPort {
    protocol::SensorType type = protocol::SensorType::NoSensor;
    std::uint8_t mode = 0;
    double valid_at_s = 0.0;  // InvalidData until then (a type change takes 20 ticks)
    std::uint16_t ad_raw = 1023, sensor_raw = 1023;
    std::int16_t sensor_value = 0;
    enum class Channel { Idle, Busy, Done, Error } channel = Channel::Idle;
    double busy_until_s = 0.0;  // the bus transfer ends, the bytes land in the ring
    double done_until_s = 0.0;  // the DONE state lasts one 1-ms tick
    std::uint8_t rx = 0;
    std::array<std::uint8_t, 16> tx{};
    std::uint8_t tx_size = 0;
    // The 16-byte receive ring: LSWRITE never clears it, a finished read appends to it,
    // LSREAD takes every ready byte (c_lowspeed.c, c_cmd.c cCmdLSRead).
    std::array<std::uint8_t, 16> ring{};
    std::uint8_t in = 0, out = 0;
    std::uint8_t ready() const noexcept { return static_cast<std::uint8_t>((in - out) & 15); }
  };

  void step();
  void finish_i2c(InputPort& port);
  bool lowspeed(const InputPort& p) const;
  protocol::Status ls_check_status(const InputPort& p) const;
  // LSWRITE's work (cCmdLSWrite), for the direct command and the helper model.
  protocol::Status ls_write(InputPort& p, std::span<const std::uint8_t> tx, std::uint8_t rx_length);
  void reset_devices();
  void update_program();
  void end_program();
  // The helper model (sim/helper_model.cpp), run every physics step.
  void run_helper();
  bool helper_take_command();
  void helper_apply_hello(const protocol::helper::HelloCommand& hello);
  void helper_hello_done();
  void helper_watchdog();
  bool helper_begin_sample();
  void helper_compass_poll();
  void helper_finish_sample();
  bool helper_stream_free() const noexcept;
  bool helper_bt_write(std::span<const std::uint8_t> frame);
  void helper_mailbox_write(std::span<const std::uint8_t> frame);
  void helper_brake();
  void helper_coast(std::uint8_t left, std::uint8_t right);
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
  double last_activity_s_ = 0.0;  // the sleep timer's last reset
  bool asleep_ = false;
  ProgramState program_state_ = ProgramState::None;
  std::string program_;           // the running (or loading) program's name
  double program_event_s_ = 0.0;  // Loading: when it runs; EndScreen: when the screen ends
  double deactivate_at_s_ = -1.0; // a stop's first device reset is due (about 1 ms after it)
  std::uint32_t device_resets_ = 0;
  // A message queue as the firmware keeps it (c_cmd.h MESSAGES_PER_QUEUE): five
  // messages, a full queue drops its oldest (cCmdMessageWrite); fixed storage, no heap.
  struct MessageQueue {
    std::array<protocol::ByteBuffer<59>, 5> items{};
    std::uint8_t head = 0, count = 0;
    bool empty() const noexcept { return count == 0; }
    std::size_t size() const noexcept { return count; }
    const protocol::ByteBuffer<59>& front() const noexcept { return items[head]; }
    void pop_front() noexcept {
      head = static_cast<std::uint8_t>((head + 1) % items.size());
      --count;
    }
    void push_back(const protocol::ByteBuffer<59>& m) noexcept {
      if (count == items.size()) pop_front();
      items[(head + count) % items.size()] = m;
      ++count;
    }
    void clear() noexcept { head = count = 0; }
  };
  std::array<MessageQueue, 20> mailboxes_{};
  FileStore files_;
  int program_handle_ = -1;  // the loader handle the VM holds while the program runs
  ProgramKind program_kind_ = ProgramKind::None;
  HelperModel helper_;
  ProgramStream* stream_ = nullptr;
  std::int64_t stream_busy_ns_ = 0;
  bool dirty_comm_ = false;     // VarsCmd.DirtyComm: the program wrote to Bluetooth
  bool stream_closed_ = false;  // and has ended since
  std::int64_t stream_last_sent_ns_ = -1;  // brick time of the last telegram sent (-1: none)
};

}  // namespace nxtloop::sim
