// SPDX-License-Identifier: GPL-3.0-or-later
// The helper model (sim/helper_model.hpp): protocol/helper/nxtloop_helper.nxc step by step,
// as members of the emulated brick. Each step names the NXC function it stands for.
#include <cmath>

#include "sim/emulated_brick.hpp"

namespace nxtloop::sim {

using namespace protocol;
namespace h = protocol::helper;
using Stage = HelperModel::Stage;

void EmulatedBrick::run_helper() {
  HelperModel& m = helper_;
  const std::int64_t now = elapsed_ns_;
  // task main: a pending coast is done when its time comes (the main loop wakes for it).
  if (m.configured && m.coast_at_ns >= 0 && now >= m.coast_at_ns) {
    helper_coast(m.config.left_port, m.config.right_port);
  }
  // Every step that takes no time runs now; a step that waits returns until its time.
  for (int guard = 0; guard < 64; ++guard) {
    switch (m.stage) {
      case Stage::Idle:
        if (!m.configured) {
          // task main, before the first hello: takeCommands, then Wait(WAIT_HELLO_POLL_MS).
          if (now < m.next_poll_ns) return;
          m.in_cycle = false;
        } else {
          // The cycle: at the deadline; more than a period late, from now.
          if (now < m.deadline_ns) return;
          if (now - m.deadline_ns > std::int64_t{m.config.period_ms} * HelperModel::kMs) m.deadline_ns = now;
          m.in_cycle = true;
        }
        m.taken = 0;
        m.stage = Stage::Commands;
        break;
      case Stage::Commands:
        if (helper_take_command()) break;  // one message taken (a hello may wait now)
        if (!m.in_cycle) {
          if (!m.configured) m.next_poll_ns = now + HelperModel::kHelloPollNs;
          m.stage = Stage::Idle;  // configured: the first cycle starts at once
          break;
        }
        helper_watchdog();
        if (helper_begin_sample()) break;  // the compass read takes its time
        m.deadline_ns += std::int64_t{m.config.period_ms} * HelperModel::kMs;
        m.stage = Stage::Idle;
        break;
      case Stage::HelloWaitFree:
        // sendHelloFrame: waitStreamFree(BT_HELLO_WAIT_MS), then BluetoothWrite...
        if (helper_stream_free()) {
          helper_bt_write(m.hello_frame);
          m.stage = Stage::HelloDrain;
          m.stage_start_ns = now;
          break;
        }
        if (now - m.stage_start_ns < HelperModel::kBtHelloWaitNs) return;
        m.skipped = true;
        ++m.frames_skipped;
        helper_hello_done();
        break;
      case Stage::HelloDrain:
        // ...and waitStreamFree(COMPASS_TIMEOUT_MS): the hello leaves before any sample.
        if (!helper_stream_free() && now - m.stage_start_ns < HelperModel::kCompassTimeoutNs) return;
        helper_hello_done();
        break;
      case Stage::CompassPoll:
        if (now < m.next_poll_ns) return;
        helper_compass_poll();
        if (m.stage == Stage::CompassPoll) return;
        break;
    }
  }
}

// takeCommands, one message: false when there is none left (or MAX_MSGS_PER_CYCLE taken).
bool EmulatedBrick::helper_take_command() {
  HelperModel& m = helper_;
  auto& inbox = mailboxes_[h::kCommandInbox];
  if (m.taken >= HelperModel::kMaxMessagesPerCycle || inbox.empty()) return false;
  // ReceiveMessage with remove: c_cmd.c cCmdWrapMessageRead -> cCmdMessageRead.
  const auto msg = inbox.front();
  inbox.pop_front();
  ++m.taken;
  // The text is the message without its NUL (MESSAGEWRITE takes only NUL-terminated data);
  // parseMsg reads it as parse_command does.
  const auto bytes = msg.view();
  std::size_t n = 0;
  while (n < bytes.size() && bytes[n] != 0) ++n;
  const auto command = h::parse_command({reinterpret_cast<const char*>(bytes.data()), n});
  if (!command) return true;
  ++m.commands;
  m.last_command_ns = elapsed_ns_;  // any command feeds the watchdog
  if (!m.watchdog_tripped) last_activity_s_ = seconds();  // ResetSleepTimer (c_cmd.c cCmdWrapKeepAlive)
  if (const auto* hello = std::get_if<h::HelloCommand>(&*command)) {
    helper_apply_hello(*hello);
  } else if (const auto* motor = std::get_if<h::MotorCommand>(&*command)) {
    if (!m.configured) return true;  // taken, but nothing runs before a hello
    // applyMotor: OnFwdEx(port, power, RESET_NONE) on each: MOTORON | BRAKE, regulation
    // idle, RUNNING, no tacho limit, no counter reset.
    for (const auto& [port, power] :
         {std::pair{m.config.left_port, motor->left}, std::pair{m.config.right_port, motor->right}}) {
      motors_[port].set_output_state(
          {port, power, static_cast<std::uint8_t>(output_mode::kMotorOn | output_mode::kBrake), RegulationMode::Idle,
           0, RunState::Running, 0});
    }
    m.coast_at_ns = -1;
    m.ack = motor->seq;
    m.armed = true;
    m.watchdog_tripped = false;
  } else if (const auto* stop = std::get_if<h::StopCommand>(&*command)) {
    if (!m.configured) return true;
    helper_brake();  // applyStop: brakeBoth
    m.ack = stop->seq;
    m.armed = false;
  }
  return true;
}

void EmulatedBrick::helper_apply_hello(const h::HelloCommand& hello) {
  HelperModel& m = helper_;
  // applyHello: other motor ports leave nothing running on the old ones.
  if (m.configured && (hello.left_port != m.config.left_port || hello.right_port != m.config.right_port)) {
    helper_coast(m.config.left_port, m.config.right_port);
    m.armed = false;
  }
  const std::uint8_t old_compass = m.config.compass_port;  // kNoPort before the first hello
  m.config = hello;  // period and watchdog already clamped by parse_command
  if (hello.transport != h::Transport::Mailbox) m.hello_waiting = false;
  // The compass port: the old one back to NO_SENSOR, the new one SetSensorLowspeed
  // (LOWSPEED_9V), which keeps its data invalid for a while (a type change).
  const auto set_type = [&](std::uint8_t port, SensorType type) {
    auto& p = inputs_[port];
    if (p.type != type) p.valid_at_s = seconds() + kSensorTypeChangeSeconds;
    p.type = type;
    p.mode = sensor_mode::kRaw;
  };
  if (hello.compass_port != old_compass) {
    if (old_compass != h::kNoPort) set_type(old_compass, SensorType::NoSensor);
    if (hello.compass_port != h::kNoPort) set_type(hello.compass_port, SensorType::LowSpeed9V);
  }
  // buildHelloFrame: the brick time now.
  h::Hello reply;
  reply.version = h::kVersion;
  reply.brick_ms = static_cast<std::uint32_t>(elapsed_ns_ / HelperModel::kMs);
  reply.nonce = hello.nonce;
  reply.period_ms = hello.period_ms;
  reply.watchdog_ms = hello.watchdog_ms;
  reply.compass_port = hello.compass_port;
  reply.left_port = hello.left_port;
  reply.right_port = hello.right_port;
  reply.transport = hello.transport;
  h::encode_hello(reply, m.hello_frame);
  // sendHelloFrame
  if (hello.transport == h::Transport::Stream) {
    m.stage = Stage::HelloWaitFree;
    m.stage_start_ns = elapsed_ns_;
    return;
  }
  helper_mailbox_write(m.hello_frame);
  m.hello_waiting = true;  // samples leave it alone until the host has read it
  m.hello_tick_ns = elapsed_ns_;
  helper_hello_done();
}

void EmulatedBrick::helper_hello_done() {
  HelperModel& m = helper_;
  // The rest of applyHello: the first hello starts sampling at once.
  if (!m.configured) {
    m.configured = true;
    m.deadline_ns = elapsed_ns_;
  }
  m.stage = Stage::Commands;  // takeCommands goes on with the next message
}

void EmulatedBrick::helper_watchdog() {
  HelperModel& m = helper_;
  if (!m.armed || elapsed_ns_ - m.last_command_ns < std::int64_t{m.config.watchdog_ms} * HelperModel::kMs) return;
  helper_brake();
  m.armed = false;
  m.watchdog_tripped = true;
}

// sampleAndSend up to the compass read; false when there is nothing left to wait for.
bool EmulatedBrick::helper_begin_sample() {
  HelperModel& m = helper_;
  const std::int64_t now = elapsed_ns_;
  if (m.hello_waiting) {
    // checkHelloWaiting: is our hello still at the head of outbox 11?
    const auto& box = mailboxes_[h::kFrameOutbox];
    if (now - m.hello_tick_ns > HelperModel::kHelloKeepNs + std::int64_t{m.config.period_ms} * HelperModel::kMs ||
        box.empty() || box.front().size < 2 ||
        box.front().data[1] != static_cast<std::uint8_t>(h::FrameKind::Hello)) {
      m.hello_waiting = false;
    }
    if (m.hello_waiting) return false;  // no sample: it would replace the hello
  }
  m.sample = {};
  m.sample.brick_ms = static_cast<std::uint32_t>(now / HelperModel::kMs);
  m.sample.left_count = motors_[m.config.left_port].output_state(m.config.left_port).rotation_count;
  m.sample.right_count = motors_[m.config.right_port].output_state(m.config.right_port).rotation_count;
  m.sample.heading_deg = -1;
  m.compass_failed = false;
  if (m.config.compass_port != h::kNoPort) {
    // readCompass: LSWRITE [02 42], 2 bytes back, on the brick's own port (the program's
    // LowspeedWrite: c_cmd.c cCmdWrapCommLSWrite -> cCmdLSWrite).
    m.compass_failed = true;
    static constexpr std::array<std::uint8_t, 2> kRequest{0x02, 0x42};
    if (ls_write(inputs_[m.config.compass_port], kRequest, 2) == Status::Success) {
      m.stage = Stage::CompassPoll;
      m.stage_start_ns = now;
      m.next_poll_ns = now + HelperModel::kCompassFirstPollNs;
      return true;
    }
  }
  helper_finish_sample();
  return false;
}

void EmulatedBrick::helper_compass_poll() {
  HelperModel& m = helper_;
  const std::int64_t now = elapsed_ns_;
  auto& port = inputs_[m.config.compass_port];
  // readCompass: poll LowspeedStatus every ms while it is pending, for COMPASS_TIMEOUT_MS
  // (c_cmd.c cCmdWrapCommLSCheckStatus -> cCmdLSCheckStatus).
  const Status status = ls_check_status(port);
  if (status == Status::PendingCommunication) {
    if (now - m.stage_start_ns < HelperModel::kCompassTimeoutNs) {
      m.next_poll_ns = now + HelperModel::kMs;
      return;
    }
  } else if (status == Status::Success && port.ready() >= 2) {
    // LowspeedRead of 2 bytes, oldest first (c_cmd.c cCmdWrapCommLSRead -> cCmdLSRead):
    // heading = 2 x register 0x42 + register 0x43.
    std::array<std::uint8_t, 2> b{};
    for (auto& byte : b) {
      byte = port.ring[port.out];
      port.out = static_cast<std::uint8_t>((port.out + 1) & 15);
    }
    const int heading = 2 * b[0] + b[1];
    if (heading <= 359) {
      m.sample.heading_deg = static_cast<std::int16_t>(heading);
      m.compass_failed = false;
    }
  }
  helper_finish_sample();
  m.deadline_ns += std::int64_t{m.config.period_ms} * HelperModel::kMs;
  m.stage = Stage::Idle;
}

// The rest of sampleAndSend: the battery, the flags, the frame, sendSampleFrame.
void EmulatedBrick::helper_finish_sample() {
  HelperModel& m = helper_;
  h::Sample& s = m.sample;
  s.battery_mv = static_cast<std::uint16_t>(std::lround(battery_mv_));
  s.flags = 0;
  if (m.watchdog_tripped) s.flags |= h::flag::kWatchdog;
  if (m.compass_failed) s.flags |= h::flag::kCompassError;
  if (m.skipped) s.flags |= h::flag::kFrameSkipped;
  s.seq = ++m.seq;  // 1 for the first sample, wrapping
  s.ack = m.ack;
  std::array<std::uint8_t, h::kSampleFrameSize> frame{};
  h::encode_sample(s, frame);
  if (m.config.transport == h::Transport::Mailbox) {
    helper_mailbox_write(frame);
  } else if (helper_stream_free()) {
    helper_bt_write(frame);
  } else {
    m.skipped = true;
    ++m.frames_skipped;
  }
}

bool EmulatedBrick::helper_stream_free() const noexcept {
  // BluetoothStatus(0) is NO_ERR: a host is on connection 0 (else ERR_COMM_CHAN_NOT_READY)
  // and the last write is done (else STAT_COMM_PENDING) (c_cmd.c cCmdWrapCommBTCheckStatus).
  if (stream_ == nullptr) return false;
  return stream_last_sent_ns_ < 0 || elapsed_ns_ - stream_last_sent_ns_ >= stream_busy_ns_;
}

bool EmulatedBrick::helper_bt_write(std::span<const std::uint8_t> frame) {
  // BluetoothWrite on connection 0 (cCmdWrapCommBTWrite: cCommReq SENDDATA).
  HelperModel& m = helper_;
  stream_last_sent_ns_ = elapsed_ns_;
  dirty_comm_ = true;  // cCmdWrapCommBTWrite sets VarsCmd.DirtyComm
  stream_->program_output(frame, now());
  m.skipped = false;
  ++m.frames_sent;
  return true;
}

void EmulatedBrick::helper_mailbox_write(std::span<const std::uint8_t> frame) {
  // emptyOutbox, then MessageWrite of the whole byte array to outbox 11 (the program's
  // MessageWrite stores the array's count, cCmdWrapMessageWrite; no NUL is added).
  HelperModel& m = helper_;
  auto& box = mailboxes_[h::kFrameOutbox];
  box.clear();
  box.push_back(ByteBuffer<59>::from(frame));
  m.skipped = false;
  ++m.frames_sent;
}

void EmulatedBrick::helper_brake() {
  // brakeBoth: OffEx(RESET_NONE) on both ports, coast COAST_DELAY_MS later.
  HelperModel& m = helper_;
  for (const auto port : {m.config.left_port, m.config.right_port}) {
    motors_[port].set_output_state(
        {port, 0, static_cast<std::uint8_t>(output_mode::kMotorOn | output_mode::kBrake), RegulationMode::Idle, 0,
         RunState::Running, 0});
  }
  m.coast_at_ns = elapsed_ns_ + HelperModel::kCoastAfterNs;
}

void EmulatedBrick::helper_coast(std::uint8_t left, std::uint8_t right) {
  // coastBoth: CoastEx(RESET_NONE): power 0, mode 0, run state IDLE.
  for (const auto port : {left, right}) {
    motors_[port].set_output_state({port, 0, 0, RegulationMode::Idle, 0, RunState::Idle, 0});
  }
  helper_.coast_at_ns = -1;
}

}  // namespace nxtloop::sim
