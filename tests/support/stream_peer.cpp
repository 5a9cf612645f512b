// SPDX-License-Identifier: GPL-3.0-or-later
#include "tests/support/stream_peer.hpp"

#include <poll.h>
#include <unistd.h>

#include <chrono>

#include "protocol/framing.hpp"

namespace nxtloop::testing {

StreamPeer::StreamPeer(protocol::UniqueFd fd, ScriptedLink::Script script)
    : fd_(std::move(fd)), script_(std::move(script)), thread_([this] { run(); }) {}

StreamPeer::~StreamPeer() {
  stop_ = true;
  thread_.join();
}

void StreamPeer::run() {
  protocol::FrameReassembler in;
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds{10};
  while (!stop_ && std::chrono::steady_clock::now() < give_up) {
    pollfd p{fd_.get(), POLLIN, 0};
    if (::poll(&p, 1, 10) <= 0) continue;
    auto room = in.writable();
    const ssize_t n = ::read(fd_.get(), room.data(), room.size());
    if (n <= 0) return;
    in.commit(static_cast<std::size_t>(n));
    for (;;) {
      auto frame = in.next();
      if (!frame || !frame->has_value()) break;
      ++requests_;
      const Bytes request((*frame)->begin(), (*frame)->end());
      for (const auto& reply : script_(request)) write_all(fd_.get(), framed(reply));
    }
  }
}

void write_all(int fd, std::span<const std::uint8_t> bytes) {
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n <= 0) return;
    done += static_cast<std::size_t>(n);
  }
}

Bytes framed(std::span<const std::uint8_t> telegram) {
  Bytes out(protocol::kMaxFrameSize);
  auto n = protocol::frame_telegram(telegram, out);
  out.resize(n ? *n : 0);
  return out;
}

}  // namespace nxtloop::testing
