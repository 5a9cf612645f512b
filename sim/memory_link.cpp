// SPDX-License-Identifier: GPL-3.0-or-later
#include "sim/memory_link.hpp"

#include <algorithm>

namespace nxtloop::sim {

using protocol::Errc;
using protocol::make_error;

MemoryLink::MemoryLink(BrickServer& server, protocol::Clock& clock, std::string name)
    : server_(server), clock_(clock), name_(std::move(name)) {}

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

Result<std::size_t> MemoryLink::receive(std::span<std::uint8_t> out, protocol::Milliseconds timeout) {
  const auto now = clock_.now();
  const auto deadline = now + timeout;
  if (count_ > 0 && queue_[head_].due <= deadline) {
    const auto& p = queue_[head_];
    clock_.sleep_until(p.due);
    const auto n = std::min(out.size(), p.reply.size);
    std::copy_n(p.reply.bytes.begin(), n, out.begin());
    head_ = (head_ + 1) % kCapacity;
    --count_;
    return n;
  }
  if (closed_) return make_error(Errc::Disconnected, "the emulated brick dropped the link");
  clock_.sleep_until(deadline);
  if (!server_.advance_to(clock_.now())) closed_ = true;
  return make_error(Errc::Timeout, "no reply in time");
}

InProcessBrick::InProcessBrick(InProcessBrickOptions options, protocol::Clock& clock)
    : brick_(std::move(options.robot), options.seed),
      server_(brick_, options.latency, options.faults, options.seed, "emu"),
      link_(server_, clock, "emu") {
  server_.advance_to(clock.now());
}

}  // namespace nxtloop::sim
