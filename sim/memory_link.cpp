// SPDX-License-Identifier: GPL-3.0-or-later
#include "sim/memory_link.hpp"

#include <algorithm>

namespace nxtloop::sim {

using protocol::Errc;
using protocol::make_error;

MemoryLink::MemoryLink(BrickServer& server, protocol::Clock& clock, std::string name, bool carries_program_frames)
    : server_(server), clock_(clock), name_(std::move(name)), carries_frames_(carries_program_frames) {
  if (carries_frames_) server_.set_program_stream(true);
}

MemoryLink::~MemoryLink() {
  if (carries_frames_) server_.set_program_stream(false);
}

Result<void> MemoryLink::send(std::span<const std::uint8_t> telegram, protocol::Milliseconds) {
  if (closed_) return make_error(Errc::Disconnected, "the emulated brick dropped the link");
  if (telegram.empty() || telegram.size() > protocol::kMaxTelegramSize) {
    return make_error(Errc::InvalidArgument, "a telegram is 1 to 64 bytes");
  }
  auto outcome = server_.handle(telegram, clock_.now());
  if (outcome.reply.size > 0) {
    if (count_ == kCapacity) return make_error(Errc::IoError, "more than 32 replies left unread");
    queue_[(head_ + count_) % kCapacity] = Pending{outcome.reply, outcome.due};
    ++count_;
  }
  if (outcome.disconnect) closed_ = true;
  return {};
}

Result<std::size_t> MemoryLink::deliver_reply(std::span<std::uint8_t> out) {
  const auto& p = queue_[head_];
  clock_.sleep_until(p.due);
  const auto n = std::min(out.size(), p.reply.size);
  std::copy_n(p.reply.bytes.begin(), n, out.begin());
  head_ = (head_ + 1) % kCapacity;
  --count_;
  return n;
}

Result<std::size_t> MemoryLink::timed_out(protocol::Clock::time_point deadline) {
  if (closed_) return make_error(Errc::Disconnected, "the emulated brick dropped the link");
  clock_.sleep_until(deadline);
  if (!server_.advance_to(clock_.now())) closed_ = true;
  return make_error(Errc::Timeout, "no reply in time");
}

Result<std::size_t> MemoryLink::receive(std::span<std::uint8_t> out, protocol::Milliseconds timeout) {
  const auto deadline = clock_.now() + timeout;
  if (!carries_frames_) {
    if (count_ > 0 && queue_[head_].due <= deadline) return deliver_reply(out);
    return timed_out(deadline);
  }
  // Replies and pushed frames, in the order they arrive. A frame the program has not
  // written yet arrives after the horizon: the brick's next step plus the least latency.
  // So an item known and due before the horizon goes first; otherwise the brick is
  // advanced one step, so that it is never ahead of the host's clock when the host has the
  // item: a command the host sends on it reaches the brick at the host's time, not later.
  const auto step = server_.brick().step_duration();
  for (;;) {
    const PushedTelegram* push = server_.next_push();
    const bool have_reply = count_ > 0;
    const bool push_first = push != nullptr && (!have_reply || push->due < queue_[head_].due);
    const bool known = have_reply || push != nullptr;
    const auto due = push_first ? push->due : (have_reply ? queue_[head_].due : deadline);
    const bool more_possible = server_.program_stream() && !closed_;
    const auto horizon = server_.push_horizon() + step;
    if (known && (!more_possible || due <= horizon)) {
      if (due > deadline) return timed_out(deadline);
      if (!push_first) return deliver_reply(out);
      PushedTelegram p;
      server_.take_push(p);
      clock_.sleep_until(p.due);
      const auto n = std::min(out.size(), p.telegram.size);
      std::copy_n(p.telegram.bytes.begin(), n, out.begin());
      return n;
    }
    if (!more_possible || horizon > deadline) return timed_out(deadline);
    if (!server_.advance_to(server_.brick().now() + step)) closed_ = true;
  }
}

InProcessBrick::InProcessBrick(InProcessBrickOptions options, protocol::Clock& clock)
    : brick_(std::move(options.robot), options.seed),
      server_(brick_, options.latency, options.faults, options.seed, "emu"),
      link_(server_, clock, "emu", options.program_frames.value_or(options.latency.stream)) {
  server_.advance_to(clock.now());
}

}  // namespace nxtloop::sim
