// SPDX-License-Identifier: GPL-3.0-or-later
#include "protocol/brick_client.hpp"

#include <fmt/ranges.h>

#include "protocol/clock.hpp"
#include "protocol/logging.hpp"

namespace nxtloop::protocol {

BrickClient::BrickClient(Link& link, ClientOptions options)
    : link_(link), options_(options), log_(logging::get("protocol.client")) {}

Result<void> BrickClient::check_room(Opcode opcode) const {
  // Telegrams out from the oldest unread request on, this one included. With no request
  // pending the brick takes every telegram as it comes.
  const std::uint64_t in_flight = pending_count_ == 0 ? 0 : sent_ - pending_[pending_head_].seq;
  if (pending_count_ < kMaxPending && in_flight + 1 <= max_pending()) return {};
  Error e = make_error(Errc::TooManyPending, "collect the replies already requested first");
  e.opcode = static_cast<std::uint8_t>(opcode);
  e.expected = static_cast<std::int32_t>(max_pending());
  return e;
}

Result<void> BrickClient::transmit(std::span<const std::uint8_t> telegram, std::uint8_t opcode) {
  log_->debug("{} > {:02x}", link_.name(), fmt::join(telegram, " "));
  auto sent = link_.send(telegram, options_.timeout);
  if (!sent) {
    Error e = sent.error();
    e.opcode = opcode;
    return e;
  }
  ++sent_;
  return {};
}

Result<std::span<const std::uint8_t>> BrickClient::next_reply(std::uint8_t opcode,
                                                              std::span<std::uint8_t> buf) {
  if (pending_count_ == 0 || pending_[pending_head_].opcode != opcode) {
    Error e = make_error(Errc::UnexpectedReply, pending_count_ == 0
                                                    ? "no request is waiting for a reply"
                                                    : "replies must be collected in request order");
    e.opcode = opcode;
    return e;
  }
  pending_head_ = (pending_head_ + 1) % kMaxPending;
  --pending_count_;
  const auto deadline = wait_deadline(options_.timeout);
  std::size_t frames = 0;
  for (;;) {
    const auto left = wait_left(deadline, options_.timeout, frames);
    auto got = !left ? Result<std::size_t>{make_error(Errc::Timeout, "no reply among the program's frames")}
                     : link_.receive(buf, *left);
    if (!got) {
      Error e = got.error();
      e.opcode = opcode;
      // The reply may still come; the next wait must not take it for its own.
      if (e.code == Errc::Timeout) ++stale_;
      return e;
    }
    const auto telegram = buf.first(*got);
    if (set_aside(telegram)) {
      ++frames;
      continue;
    }
    ++replies_;
    log_->debug("{} < {:02x}", link_.name(), fmt::join(telegram, " "));
    const bool is_reply =
        telegram.size() >= 2 && telegram[0] == static_cast<std::uint8_t>(TelegramType::Reply);
    if (is_reply && telegram[1] != opcode && stale_ > 0) {
      --stale_;
      log_->debug("{}: dropped a late reply to {}", link_.name(), opcode_name(telegram[1]));
      continue;
    }
    if (is_reply && telegram[1] != opcode) {
      // The answer to a later request: the awaited reply (and any between) was lost.
      for (std::size_t j = 0; j < pending_count_; ++j) {
        if (pending_[(pending_head_ + j) % kMaxPending].opcode != telegram[1]) continue;
        pending_head_ = (pending_head_ + j + 1) % kMaxPending;
        pending_count_ -= j + 1;
        Error e = make_error(Errc::Timeout, "the reply was lost: the brick answered a later request");
        e.opcode = opcode;
        return e;
      }
    }
    return std::span<const std::uint8_t>{telegram};
  }
}

Clock::time_point BrickClient::wait_deadline(Milliseconds whole) const {
  return options_.clock ? options_.clock->now() + whole : Clock::time_point{};
}

std::optional<Milliseconds> BrickClient::wait_left(Clock::time_point deadline, Milliseconds whole,
                                                   std::size_t frames) const {
  // One bound for the whole wait, however many of a program's frames come meanwhile.
  if (frames == 0) return whole;
  if (!options_.clock) return frames > kMaxFramesPerWait ? std::nullopt : std::optional<Milliseconds>{whole};
  const auto now = options_.clock->now();
  if (now >= deadline) return std::nullopt;
  const auto left = std::chrono::duration_cast<Milliseconds>(deadline - now);
  return left.count() > 0 ? std::optional<Milliseconds>{left} : std::nullopt;
}

bool BrickClient::set_aside(std::span<const std::uint8_t> telegram) noexcept {
  if (telegram.empty() || telegram[0] == static_cast<std::uint8_t>(TelegramType::Reply)) return false;
  if (frame_count_ == kFrameCapacity) {
    frame_head_ = (frame_head_ + 1) % kFrameCapacity;
    --frame_count_;
    ++frames_dropped_;
  }
  auto& f = frames_[(frame_head_ + frame_count_) % kFrameCapacity];
  f.size = static_cast<std::uint8_t>(std::min(telegram.size(), f.bytes.size()));
  std::copy_n(telegram.begin(), f.size, f.bytes.begin());
  ++frame_count_;
  return true;
}

Result<std::size_t> BrickClient::next_frame(std::span<std::uint8_t> out, Milliseconds timeout) {
  if (frame_count_ == 0) {
    for (;;) {
      auto got = link_.receive(out, timeout);
      if (!got) return got.error();
      const auto telegram = out.first(*got);
      if (set_aside(telegram)) break;
      // A reply: one owed to a request given up on, or one nobody waits for.
      if (stale_ > 0) {
        --stale_;
        ++replies_;
      } else {
        log_->debug("{}: dropped a reply no request waits for ({} bytes)", link_.name(), telegram.size());
      }
    }
  }
  const auto& f = frames_[frame_head_];
  const std::size_t n = std::min<std::size_t>(f.size, out.size());
  std::copy_n(f.bytes.begin(), n, out.begin());
  frame_head_ = (frame_head_ + 1) % kFrameCapacity;
  --frame_count_;
  return n;
}

void BrickClient::drain(Milliseconds wait) {
  abandon_pending();
  std::array<std::uint8_t, kMaxTelegramSize> buf{};
  // One bound, as for a reply: a program streaming frames must not keep the drain going.
  const auto deadline = wait_deadline(wait);
  std::size_t frames = 0;
  while (stale_ > 0) {
    const auto left = wait_left(deadline, wait, frames);
    auto got = left ? link_.receive(buf, *left) : Result<std::size_t>{make_error(Errc::Timeout, "drain")};
    if (!got) {
      stale_ = 0;  // lost, or so late that no timeout would have waited for it
      return;
    }
    if (set_aside(std::span<const std::uint8_t>{buf}.first(*got))) {
      ++frames;
      continue;
    }
    ++replies_;
    --stale_;
    log_->debug("{}: drained a late reply ({} bytes)", link_.name(), *got);
  }
}

// A name over 19 characters fills all 20 bytes, and StartProgram::invalid refuses it.
Result<void> BrickClient::start_program(std::string_view file_name, ReplyRequest reply) {
  return ack(StartProgram{FileName::from(file_name)}, reply);
}

Result<void> BrickClient::stop_program(ReplyRequest reply) {
  return ack(StopProgram{}, reply);
}

Result<void> BrickClient::play_sound_file(std::string_view file_name, bool loop,
                                          ReplyRequest reply) {
  return ack(PlaySoundFile{loop, FileName::from(file_name)}, reply);
}

Result<void> BrickClient::play_tone(std::uint16_t frequency_hz, std::uint16_t duration_ms,
                                    ReplyRequest reply) {
  return ack(PlayTone{frequency_hz, duration_ms}, reply);
}

Result<void> BrickClient::set_output_state(const SetOutputState& state, ReplyRequest reply) {
  return ack(state, reply);
}

Result<void> BrickClient::set_input_mode(std::uint8_t port, SensorType type, std::uint8_t mode,
                                         ReplyRequest reply) {
  return ack(SetInputMode{port, type, mode}, reply);
}

Result<OutputState> BrickClient::get_output_state(std::uint8_t port) {
  return call(GetOutputState{port});
}

Result<InputValues> BrickClient::get_input_values(std::uint8_t port) {
  return call(GetInputValues{port});
}

Result<void> BrickClient::reset_input_scaled_value(std::uint8_t port, ReplyRequest reply) {
  return ack(ResetInputScaledValue{port}, reply);
}

Result<void> BrickClient::message_write(std::uint8_t inbox, std::string_view text,
                                        ReplyRequest reply) {
  if (text.size() > 58) {
    Error e = make_error(Errc::InvalidArgument, "a message is at most 58 characters and its NUL");
    e.opcode = static_cast<std::uint8_t>(Opcode::MessageWrite);
    return e;
  }
  return ack(MessageWrite::text(inbox, text), reply);
}

Result<void> BrickClient::reset_motor_position(std::uint8_t port, bool relative,
                                               ReplyRequest reply) {
  return ack(ResetMotorPosition{port, relative}, reply);
}

Result<BatteryLevel> BrickClient::get_battery_level() {
  return call(GetBatteryLevel{});
}

Result<void> BrickClient::stop_sound_playback(ReplyRequest reply) {
  return ack(StopSoundPlayback{}, reply);
}

Result<SleepTimeLimit> BrickClient::keep_alive() {
  return call(KeepAlive{});
}

Result<void> BrickClient::keep_alive_no_reply() {
  return send(KeepAlive{});
}

Result<LsStatus> BrickClient::ls_get_status(std::uint8_t port) {
  return call(LsGetStatus{port});
}

Result<void> BrickClient::ls_write(std::uint8_t port, std::span<const std::uint8_t> tx,
                                   std::uint8_t rx_length, ReplyRequest reply) {
  if (tx.size() > 16) {
    Error e = make_error(Errc::InvalidArgument, "an I2C write is at most 16 bytes");
    e.opcode = static_cast<std::uint8_t>(Opcode::LsWrite);
    return e;
  }
  return ack(LsWrite{port, ByteBuffer<16>::from(tx), rx_length}, reply);
}

Result<LsData> BrickClient::ls_read(std::uint8_t port) {
  return call(LsRead{port});
}

Result<ProgramName> BrickClient::get_current_program_name() {
  return call(GetCurrentProgramName{});
}

Result<Message> BrickClient::message_read(std::uint8_t remote_inbox, std::uint8_t local_inbox,
                                          bool remove) {
  return call(MessageRead{remote_inbox, local_inbox, remove});
}

Result<FirmwareVersion> BrickClient::get_firmware_version() {
  return call(GetFirmwareVersion{});
}

Result<DeviceInfo> BrickClient::get_device_info() {
  return call(GetDeviceInfo{});
}

Result<IoMapData> BrickClient::read_io_map(std::uint32_t module_id, std::uint16_t offset,
                                           std::uint16_t count) {
  auto r = call(ReadIoMap{module_id, offset, count});
  if (!r) return r.error();
  // On success the brick echoes the module id and returns every byte asked for (a count
  // within one reply is never cut, c_comm.c:879-896): anything else is not our answer.
  if (r->module_id != module_id || r->data.size != count) {
    Error e =
        make_error(Errc::BadField, "the reply's module id or byte count is not the request's");
    e.opcode = static_cast<std::uint8_t>(Opcode::ReadIoMap);
    e.expected = count;
    e.actual = r->data.size;
    return e;
  }
  return r;
}

namespace {
Error file_name_error(Opcode op) {
  Error e = make_error(Errc::InvalidArgument, "a file name on the brick is 1 to 19 characters");
  e.opcode = static_cast<std::uint8_t>(op);
  return e;
}
}  // namespace

Result<FileHandle> BrickClient::open_write(std::string_view file_name, std::uint32_t size) {
  if (!FileName::fits(file_name, true)) return file_name_error(Opcode::OpenWrite);
  return call(OpenWrite{FileName::from(file_name), size});
}

Result<FileWritten> BrickClient::write(std::uint8_t handle, std::span<const std::uint8_t> data) {
  if (data.size() > kMaxWriteChunk) {
    Error e = make_error(Errc::InvalidArgument, "a WRITE carries at most 61 bytes");
    e.opcode = static_cast<std::uint8_t>(Opcode::Write);
    return e;
  }
  return call(Write{handle, ByteBuffer<kMaxWriteChunk>::from(data)});
}

Result<FileHandle> BrickClient::close(std::uint8_t handle) { return call(Close{handle}); }

Result<DeletedFile> BrickClient::delete_file(std::string_view file_name) {
  if (!FileName::fits(file_name, true)) return file_name_error(Opcode::Delete);
  return call(Delete{FileName::from(file_name)});
}

Result<FoundFile> BrickClient::find_first(std::string_view pattern) {
  if (!FileName::fits(pattern, true)) return file_name_error(Opcode::FindFirst);
  return call(FindFirst{FileName::from(pattern)});
}

Result<FoundFile> BrickClient::find_next(std::uint8_t handle) { return call(FindNext{handle}); }

}  // namespace nxtloop::protocol
