// SPDX-License-Identifier: GPL-3.0-or-later
// The host's side of the direct-command protocol over one link: one method per command,
// named after it (as nxt-python does), plus the generic forms they are built from.
//
//   call(cmd)        send with reply wanted, wait for the reply, decode it
//   send(cmd)        send with type 0x80/0x81: the brick answers nothing; only for commands
//                    that do something then (has_effect_without_reply), checked at compile time
//   request(cmd)     send with reply wanted, do not wait (pipelining)
//   collect<Cmd>()   the reply to the oldest request, which must be a Cmd
//
// Every reply costs a Bluetooth round trip, so a control cycle requests what it needs back
// to back and collects the replies in order. A reply to another opcode is an error, except
// that replies owed to requests that timed out earlier are recognised and dropped, and that a
// reply answering a later request means the awaited one was lost (a brick can lose a reply,
// d_bt.r): that is a Timeout.
//
// The pipeline is bounded by the link (Link::max_pending, 3 on USB): counted from the
// oldest request whose reply is unread, no more telegrams than that go out, whether they
// want a reply or not; past it request() and send() refuse with TooManyPending.
//
// A program on the brick may send telegrams of its own on a Bluetooth stream (the brick
// helper's frames, protocol/helper/CONTRACT.md): any telegram whose byte 0 is not a reply's
// (0x02) is one. Waiting for a reply sets such frames aside, in order (the newest
// kFrameCapacity of them; older ones are counted as dropped), and next_frame() hands them
// out; they are not replies and cost no round trip.
//
// Each wait is bounded by the client's timeout. Nothing here allocates after construction.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string_view>

#include "protocol/clock.hpp"
#include "protocol/codec.hpp"
#include "protocol/link.hpp"

namespace spdlog {
class logger;
}

namespace nxtloop::protocol {

struct ClientOptions {
  Milliseconds timeout{1000};  // per reply
  // The clock the link waits on. While a program's frames keep coming, a wait for a reply
  // ends at the timeout by this clock; without one it ends after kMaxFramesPerWait frames.
  Clock* clock = nullptr;
};

class BrickClient {
 public:
  static constexpr std::size_t kMaxPending = kDefaultMaxPending;

  explicit BrickClient(Link& link, ClientOptions options = {});

  Link& link() noexcept { return link_; }
  const ClientOptions& options() const noexcept { return options_; }
  // Replies received so far (each is a round trip the link paid for).
  std::uint64_t replies_received() const noexcept { return replies_; }
  std::size_t pending() const noexcept { return pending_count_; }
  static constexpr std::size_t kFrameCapacity = 16;
  static constexpr std::size_t kMaxFramesPerWait = 256;
  // Gives the client the link's clock, unless it has one (ClientOptions::clock).
  void set_clock(Clock& clock) noexcept {
    if (options_.clock == nullptr) options_.clock = &clock;
  }
  // The next telegram a program on the brick sent unasked: one set aside while a reply was
  // awaited, or the next to arrive within `timeout`. Replies that arrive meanwhile to
  // requests given up on are dropped; a reply nobody asked for is dropped and logged.
  Result<std::size_t> next_frame(std::span<std::uint8_t> out, Milliseconds timeout);
  // Frames waiting (set aside) and frames dropped because more than kFrameCapacity waited.
  std::size_t frames_waiting() const noexcept { return frame_count_; }
  std::uint64_t frames_dropped() const noexcept { return frames_dropped_; }
  // The telegrams sent until release() may leave in one write (Link::hold): a cycle's
  // commands without reply, on a Bluetooth stream. Nothing waits for a reply meanwhile.
  void hold() { link_.hold(); }
  Result<void> release() { return link_.release(options_.timeout); }
  // Forgets the frames set aside (a new session on the same link).
  void discard_frames() noexcept { frame_count_ = 0; }
  // How many telegrams may be in flight from the oldest unread reply on: the link's limit,
  // at most kMaxPending.
  std::size_t max_pending() const noexcept { return std::min(link_.max_pending(), kMaxPending); }
  // Gives up on every reply still owed (after a failed cycle): their late replies are
  // recognised and dropped, and the client can be used again at once.
  void abandon_pending() noexcept {
    stale_ += pending_count_;
    pending_count_ = 0;
  }
  // After a failed cycle: gives up on every reply still owed, then takes in those that still
  // come, waiting at most `wait` for each; one that does not come is taken as lost. The link
  // is then in step again: the next reply answers the next request.
  void drain(Milliseconds wait);

  template <class Cmd>
  Result<typename Cmd::Reply> call(const Cmd& cmd) {
    if (auto sent = request(cmd); !sent) return sent.error();
    return collect<Cmd>();
  }

  // A read command sent without a reply does nothing on a brick (is_read_command), so this
  // does not compile for one: use call() or request().
  template <class Cmd>
  requires(has_effect_without_reply<Cmd>()) Result<void> send(const Cmd& cmd) {
    if (auto full = check_room(Cmd::kOpcode); !full) return full.error();
    std::array<std::uint8_t, kMaxTelegramSize> buf{};
    auto size = encode_command(cmd, ReplyRequest::NotWanted, buf);
    if (!size) return size.error();
    return transmit(std::span{buf}.first(*size), static_cast<std::uint8_t>(Cmd::kOpcode));
  }

  template <class Cmd>
  Result<void> request(const Cmd& cmd) {
    if (auto full = check_room(Cmd::kOpcode); !full) return full.error();
    std::array<std::uint8_t, kMaxTelegramSize> buf{};
    auto size = encode_command(cmd, ReplyRequest::Wanted, buf);
    if (!size) return size.error();
    const std::uint64_t seq = sent_;
    if (auto sent = transmit(std::span{buf}.first(*size), static_cast<std::uint8_t>(Cmd::kOpcode));
        !sent) {
      return sent.error();
    }
    pending_[(pending_head_ + pending_count_) % kMaxPending] = {
        static_cast<std::uint8_t>(Cmd::kOpcode), seq};
    ++pending_count_;
    return {};
  }

  template <class Cmd>
  Result<typename Cmd::Reply> collect() {
    std::array<std::uint8_t, kMaxTelegramSize> buf{};
    auto telegram = next_reply(static_cast<std::uint8_t>(Cmd::kOpcode), buf);
    if (!telegram) return telegram.error();
    return decode_reply<Cmd>(*telegram);
  }

  // ---- one method per command --------------------------------------------------------

  // Starts the program `file_name` (e.g. "demo.rxe") stored on the brick.
  Result<void> start_program(std::string_view file_name, ReplyRequest reply = ReplyRequest::Wanted);
  // Stops the running program; BrickStatus 0xEC when none runs.
  Result<void> stop_program(ReplyRequest reply = ReplyRequest::Wanted);
  // Plays a sound file stored on the brick, once or looping.
  Result<void> play_sound_file(std::string_view file_name, bool loop,
                               ReplyRequest reply = ReplyRequest::Wanted);
  // Plays a tone of frequency_hz for duration_ms.
  Result<void> play_tone(std::uint16_t frequency_hz, std::uint16_t duration_ms,
                         ReplyRequest reply = ReplyRequest::Wanted);
  // Sets a motor's power, mode, regulation, turn ratio, run state and tacho limit.
  Result<void> set_output_state(const SetOutputState& state,
                                ReplyRequest reply = ReplyRequest::Wanted);
  // Sets an input port's sensor type and mode.
  Result<void> set_input_mode(std::uint8_t port, SensorType type, std::uint8_t mode,
                              ReplyRequest reply = ReplyRequest::Wanted);
  // A motor's state and its tacho, block tacho and rotation counts.
  Result<OutputState> get_output_state(std::uint8_t port);
  // An input port's raw, normalized, scaled and calibrated values.
  Result<InputValues> get_input_values(std::uint8_t port);
  // Resets an input's scaled value.
  Result<void> reset_input_scaled_value(std::uint8_t port,
                                        ReplyRequest reply = ReplyRequest::Wanted);
  // Writes a text message (NUL added) into inbox 0-19 of the running program.
  Result<void> message_write(std::uint8_t inbox, std::string_view text,
                             ReplyRequest reply = ReplyRequest::Wanted);
  // Resets the block tacho count (relative) or the rotation count (absolute) of a motor.
  Result<void> reset_motor_position(std::uint8_t port, bool relative,
                                    ReplyRequest reply = ReplyRequest::Wanted);
  // The battery voltage in millivolts.
  Result<BatteryLevel> get_battery_level();
  // Stops any sound playing.
  Result<void> stop_sound_playback(ReplyRequest reply = ReplyRequest::Wanted);
  // Resets the sleep timer; answers the sleep time limit.
  Result<SleepTimeLimit> keep_alive();
  // Sends KEEPALIVE with no reply: resets the sleep timer for free.
  Result<void> keep_alive_no_reply();
  // Bytes an I2C transaction has ready; BrickStatus 0x20 while it runs.
  Result<LsStatus> ls_get_status(std::uint8_t port);
  // Starts an I2C transaction: tx out (device address first), rx_length bytes back.
  Result<void> ls_write(std::uint8_t port, std::span<const std::uint8_t> tx, std::uint8_t rx_length,
                        ReplyRequest reply = ReplyRequest::Wanted);
  // The bytes an I2C transaction read; BrickStatus 0x20 while it runs.
  Result<LsData> ls_read(std::uint8_t port);
  // The name of the running program; BrickStatus 0xEC when none runs.
  Result<ProgramName> get_current_program_name();
  // Reads a message from the brick's outbox remote_inbox (10-19) into local_inbox.
  Result<Message> message_read(std::uint8_t remote_inbox, std::uint8_t local_inbox, bool remove);
  // Protocol and firmware versions.
  Result<FirmwareVersion> get_firmware_version();
  // Name, Bluetooth address, link quality and free flash.
  Result<DeviceInfo> get_device_info();
  // READ IO MAP: `count` bytes (at most kMaxIoMapRead) of module `module_id`'s IO map from
  // `offset`, in one reply; BrickStatus 0x90 for an unknown module, 0x91 for a range past
  // the map's end. With read_output_counters_request and output_counters it reads both
  // wheel motors' counters in one round trip.
  Result<IoMapData> read_io_map(std::uint32_t module_id, std::uint16_t offset, std::uint16_t count);

  // ---- files (system commands; their statuses are the loader's, 0x81-0x93) ----
  // Creates `file_name` for `size` bytes and answers its handle; FileExists (0x8F) when it
  // is there already, NoSpace (0x82) when the flash has no room.
  Result<FileHandle> open_write(std::string_view file_name, std::uint32_t size);
  // Writes at most kMaxWriteChunk bytes to an open file; answers how many were written.
  Result<FileWritten> write(std::uint8_t handle, std::span<const std::uint8_t> data);
  Result<FileHandle> close(std::uint8_t handle);
  Result<DeletedFile> delete_file(std::string_view file_name);
  // The first file matching `pattern` ("*.rxe"); FileNotFound (0x87) when none does. The
  // search's handle is closed with close() when done.
  Result<FoundFile> find_first(std::string_view pattern);
  Result<FoundFile> find_next(std::uint8_t handle);

 private:
  template <class Cmd>
  Result<void> ack(const Cmd& cmd, ReplyRequest reply) {
    if (reply == ReplyRequest::NotWanted) return send(cmd);
    auto r = call(cmd);
    if (!r) return r.error();
    return {};
  }
  // TooManyPending when one more telegram would pass the link's limit.
  Result<void> check_room(Opcode opcode) const;
  Result<void> transmit(std::span<const std::uint8_t> telegram, std::uint8_t opcode);
  Result<std::span<const std::uint8_t>> next_reply(std::uint8_t opcode,
                                                   std::span<std::uint8_t> buf);
  // True (and the telegram kept) when it is a program's frame, not a reply.
  bool set_aside(std::span<const std::uint8_t> telegram) noexcept;
  // A wait of `whole` that began now ends at the returned time (by the clock, if any);
  // wait_left says how long it may still take after `frames` of a program's frames came,
  // nullopt when it is over (without a clock: after kMaxFramesPerWait frames).
  Clock::time_point wait_deadline(Milliseconds whole) const;
  std::optional<Milliseconds> wait_left(Clock::time_point deadline, Milliseconds whole, std::size_t frames) const;

  Link& link_;
  ClientOptions options_;
  std::shared_ptr<spdlog::logger> log_;
  struct Pending {
    std::uint8_t opcode = 0;
    std::uint64_t seq = 0;  // the request's place among the telegrams sent
  };
  std::array<Pending, kMaxPending> pending_{};
  std::size_t pending_head_ = 0;
  std::size_t pending_count_ = 0;
  std::size_t stale_ = 0;  // replies still owed to requests that timed out
  std::uint64_t replies_ = 0;
  std::uint64_t sent_ = 0;  // telegrams sent
  struct Frame {
    std::array<std::uint8_t, kMaxTelegramSize> bytes{};
    std::uint8_t size = 0;
  };
  std::array<Frame, kFrameCapacity> frames_{};
  std::size_t frame_head_ = 0, frame_count_ = 0;
  std::uint64_t frames_dropped_ = 0;
};

}  // namespace nxtloop::protocol
