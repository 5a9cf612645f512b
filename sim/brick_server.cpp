// SPDX-License-Identifier: GPL-3.0-or-later
#include "sim/brick_server.hpp"

#include <fmt/ranges.h>

#include <chrono>

#include "protocol/logging.hpp"

namespace nxtloop::sim {

using namespace protocol;

namespace {

std::chrono::nanoseconds ms(double v) {
  return std::chrono::nanoseconds{static_cast<std::int64_t>(v * 1e6)};
}

// The status a brick gives a telegram it cannot execute, or none if it drops it. Lengths are
// not checked (decode_command AsFirmware), so what is left is an unknown opcode (0xBE,
// c_cmd.c cCmdHandleRemoteCommands default) and a byte count over its buffer: MESSAGEWRITE
// answers 0xC0 (RC_MESSAGE_WRITE), LSWRITE 0xED (cCmdLSWrite).
std::optional<Status> status_for(const Error& e) {
  switch (e.code) {
    case Errc::UnknownOpcode: return Status::UnknownOpcode;
    case Errc::BadField:
      return e.opcode == static_cast<std::uint8_t>(Opcode::MessageWrite) ? Status::DataOutOfRange
                                                                          : Status::IllegalSize;
    default: return std::nullopt;  // empty, wrong type, no opcode: not a command at all
  }
}

}  // namespace

BrickServer::BrickServer(EmulatedBrick& brick, LinkLatency latency, FaultPlan faults, std::uint64_t seed,
                         std::string endpoint)
    : brick_(brick),
      latency_(std::move(latency)),
      faults_(faults),
      rng_(seed ^ 0x9E3779B97F4A7C15ull),
      endpoint_(std::move(endpoint)),
      log_(logging::get("sim.server")) {
  brick_.i2c_error_rate = faults_.i2c_error_rate;
  brick_.battery_sag_mv_per_s = faults_.battery_sag_mv_per_s;
}

BrickServer::~BrickServer() {
  if (program_stream_) brick_.attach_stream(nullptr, 0);
}

void BrickServer::set_program_stream(bool carried) noexcept {
  program_stream_ = carried && !dropped_;
  brick_.attach_stream(program_stream_ ? this : nullptr, latency_.push_busy_ms);
  if (!program_stream_) push_count_ = 0;  // nobody is there to receive them
}

bool BrickServer::take_push(PushedTelegram& out) noexcept {
  if (push_count_ == 0) return false;
  out = pushes_[push_head_];
  push_head_ = (push_head_ + 1) % kPushCapacity;
  --push_count_;
  return true;
}

BrickServer::time_point BrickServer::push_horizon() const noexcept {
  return brick_.now() + ms(latency_.reply_min_ms);
}

void BrickServer::program_output(std::span<const std::uint8_t> telegram, time_point written) {
  // The firmware sends a program's telegram on the stream as it sends a reply (c_cmd.c
  // cCmdWrapCommBTWrite, c_comm.c): the same one-way latency, in order, and no turnaround.
  if (dropped_ || telegram.empty() || telegram.size() > kMaxTelegramSize) return;
  std::uniform_real_distribution<double> unit{0.0, 1.0};
  double delay = latency_.reply_min_ms;
  if (latency_.reply_max_ms > latency_.reply_min_ms) {
    delay += (latency_.reply_max_ms - latency_.reply_min_ms) * unit(rng_);
  }
  if (faults_.delay_spike_rate > 0 && unit(rng_) < faults_.delay_spike_rate) delay += faults_.delay_spike_ms;
  if (faults_.reply_loss_rate > 0 && unit(rng_) < faults_.reply_loss_rate) {
    log_->debug("{}: pushed telegram lost (fault)", endpoint_);
    return;
  }
  PushedTelegram p;
  std::copy(telegram.begin(), telegram.end(), p.telegram.bytes.begin());
  p.telegram.size = telegram.size();
  p.due = std::max(written + ms(delay), last_push_due_);
  last_push_due_ = p.due;
  if (faults_.corrupt_rate > 0 && unit(rng_) < faults_.corrupt_rate) {
    const auto i = std::uniform_int_distribution<std::size_t>{0, p.telegram.size - 1}(rng_);
    p.telegram.bytes[i] ^= static_cast<std::uint8_t>(1u << std::uniform_int_distribution<int>{0, 7}(rng_));
  }
  if (push_count_ == kPushCapacity) {
    push_head_ = (push_head_ + 1) % kPushCapacity;
    --push_count_;
    log_->debug("{}: the oldest pushed telegram dropped (queue full)", endpoint_);
  }
  pushes_[(push_head_ + push_count_) % kPushCapacity] = p;
  ++push_count_;
  log_->debug("{} >> {:02x}", endpoint_, fmt::join(p.telegram.view(), " "));
}

bool BrickServer::advance_to(time_point t) {
  if (!started_) {
    started_ = true;
    start_ = t;
    ready_at_ = t;
  }
  brick_.advance_to(t);
  if (brick_.take_stream_closed() && program_stream_ && close_stream_on_program_end_ && !dropped_) {
    dropped_ = true;
    drop_reason_ =
        "the program that wrote to Bluetooth ended: the firmware closes the stream (c_cmd.c cCmdCtrl, VM_RESET2)";
    log_->info("{}: link dropped: {}", endpoint_, drop_reason_);
  }
  if (dropped_) {
    if (program_stream_) set_program_stream(false);
    return false;
  }
  // A campaign's Drop keeps the link down for its length; its Sleep puts the brick to sleep.
  if (const auto* e = faults_.campaign ? faults_.campaign->at(t) : nullptr;
      e && (e->kind == FaultKind::Drop || e->kind == FaultKind::Sleep)) {
    faults_.campaign->mark_applied(*e);
    dropped_ = true;
    drop_reason_ = e->kind == FaultKind::Drop ? "fault campaign: the link is down"
                                              : "fault campaign: the brick fell asleep";
    log_->info("{}: link dropped: {}", endpoint_, drop_reason_);
    if (program_stream_) set_program_stream(false);
    return false;
  }
  const bool timed_out = faults_.drop_after_s > 0 && t - start_ >= ms(faults_.drop_after_s * 1000);
  const bool slept = brick_.asleep() ||
                     (faults_.sleep_after_s > 0 && brick_.seconds() >= faults_.sleep_after_s);
  if (timed_out || slept) {
    dropped_ = true;
    drop_reason_ = slept ? "the brick fell asleep (no KEEPALIVE within its sleep time)"
                         : "fault injection: the link's time ran out";
    log_->info("{}: link dropped: {}", endpoint_, drop_reason_);
    if (program_stream_) set_program_stream(false);
  }
  return !dropped_;
}

ServerOutcome BrickServer::handle(std::span<const std::uint8_t> telegram, time_point t) {
  ServerOutcome out;
  // A command that arrives during the Bluetooth turnaround waits for it.
  const time_point at = std::max(t, ready_at_);
  if (!advance_to(at)) {
    out.disconnect = true;
    return out;
  }
  ++telegrams_;
  log_->debug("{} < {:02x}", endpoint_, fmt::join(telegram, " "));
  // A campaign's episode in force: its rates for this telegram, the plan's otherwise.
  const FaultEpisode* episode = faults_.campaign ? faults_.campaign->at(at) : nullptr;
  const auto in_force = [&](FaultKind k) { return episode && episode->kind == k; };
  brick_.i2c_error_rate = in_force(FaultKind::I2cErrors) ? episode->magnitude : faults_.i2c_error_rate;
  brick_.battery_sag_mv_per_s = in_force(FaultKind::BatterySag) ? episode->magnitude : faults_.battery_sag_mv_per_s;
  if (in_force(FaultKind::I2cErrors) || in_force(FaultKind::BatterySag)) faults_.campaign->mark_applied(*episode);
  const double spike_rate = in_force(FaultKind::DelaySpike) ? 0.5 : faults_.delay_spike_rate;
  const double spike_ms = in_force(FaultKind::DelaySpike) ? episode->magnitude : faults_.delay_spike_ms;
  const double corrupt_rate = in_force(FaultKind::Corrupt) ? episode->magnitude : faults_.corrupt_rate;
  auto decoded = decode_command(telegram, CommandLength::AsFirmware);
  if (decoded) {
    out.reply = brick_.execute(*decoded);
  } else if (const auto status = status_for(decoded.error());
             status && telegram.size() >= 2 && !(telegram[0] & kNoReplyBit)) {
    out.reply = EmulatedBrick::status_reply(telegram[1], *status);
  } else {
    log_->debug("{}: dropped a telegram: {}", endpoint_, decoded.error().message());
  }

  std::uniform_real_distribution<double> unit{0.0, 1.0};
  double delay = latency_.reply_min_ms;
  if (latency_.reply_max_ms > latency_.reply_min_ms) {
    delay += (latency_.reply_max_ms - latency_.reply_min_ms) * unit(rng_);
  }
  if (spike_rate > 0 && unit(rng_) < spike_rate) {
    delay += spike_ms;
    if (in_force(FaultKind::DelaySpike)) faults_.campaign->mark_applied(*episode);
  }
  out.due = at + ms(delay);
  if (out.reply.size > 0 && faults_.reply_loss_rate > 0 && unit(rng_) < faults_.reply_loss_rate) {
    log_->debug("{}: reply lost (fault)", endpoint_);
    out.reply.size = 0;
  }
  if (out.reply.size > 0) {
    ++replies_;
    ready_at_ = out.due + ms(latency_.gap_after_reply_ms);
    if (corrupt_rate > 0 && unit(rng_) < corrupt_rate) {
      const auto i = std::uniform_int_distribution<std::size_t>{0, out.reply.size - 1}(rng_);
      out.reply.bytes[i] ^= static_cast<std::uint8_t>(1u << std::uniform_int_distribution<int>{0, 7}(rng_));
      if (in_force(FaultKind::Corrupt)) faults_.campaign->mark_applied(*episode);
    }
    log_->debug("{} > {:02x}", endpoint_, fmt::join(out.reply.view(), " "));
  }
  if (faults_.drop_after_telegrams > 0 && telegrams_ >= faults_.drop_after_telegrams) {
    dropped_ = true;
    drop_reason_ = "fault injection: the link dropped after its telegram count";
    out.disconnect = true;
    out.reply.size = 0;
    if (program_stream_) set_program_stream(false);
    log_->info("{}: link dropped after {} telegrams (fault)", endpoint_, telegrams_);
  }
  return out;
}

}  // namespace nxtloop::sim
