// SPDX-License-Identifier: GPL-3.0-or-later
#include "protocol/stream_link.hpp"

#include <fcntl.h>
#include <poll.h>

#include "protocol/fiber_loop.hpp"
#include <sys/socket.h>
#include <sys/stat.h>

#include <cerrno>
#include <chrono>
#include <cstring>

namespace nxtloop::protocol {
namespace {

using SteadyTime = std::chrono::steady_clock::time_point;

int remaining_ms(SteadyTime deadline) {
  const auto left = std::chrono::ceil<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
  return left.count() <= 0 ? 0 : static_cast<int>(left.count());
}

Error sys_error(Errc code, int err, const char* detail) {
  Error e = make_error(code, detail);
  e.sys_code = err;
  return e;
}

bool is_disconnect(int err) { return err == EPIPE || err == ECONNRESET || err == EIO || err == ENOTCONN; }

}  // namespace

StreamLink::StreamLink(UniqueFd fd, std::string name) : fd_(std::move(fd)), name_(std::move(name)) {
  struct stat st {};
  is_socket_ = ::fstat(fd_.get(), &st) == 0 && S_ISSOCK(st.st_mode);
  const int flags = ::fcntl(fd_.get(), F_GETFL);
  if (flags >= 0) ::fcntl(fd_.get(), F_SETFL, flags | O_NONBLOCK);
}

Result<void> StreamLink::send(std::span<const std::uint8_t> telegram, Milliseconds timeout) {
  if (out_of_step_) {
    return make_error(Errc::Disconnected, "a frame was cut short earlier; reopen the link");
  }
  std::array<std::uint8_t, kMaxFrameSize> frame{};
  auto framed = frame_telegram(telegram, frame);
  if (!framed) return framed.error();
  if (held_) {
    // Gathered for release(); a full buffer goes out first.
    if (gathered_size_ + *framed > gathered_.size()) {
      if (auto w = write_all(std::span{gathered_}.first(gathered_size_), timeout); !w) return w;
      gathered_size_ = 0;
    }
    std::memcpy(gathered_.data() + gathered_size_, frame.data(), *framed);
    gathered_size_ += *framed;
    return {};
  }
  return write_all(std::span{frame}.first(*framed), timeout);
}

Result<void> StreamLink::release(Milliseconds timeout) {
  held_ = false;
  if (gathered_size_ == 0) return {};
  auto w = write_all(std::span{gathered_}.first(gathered_size_), timeout);
  gathered_size_ = 0;
  return w;
}

Result<void> StreamLink::write_all(std::span<const std::uint8_t> bytes, Milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  std::size_t sent = 0;
  while (sent < bytes.size()) {
    ++calls_.writes;
    const ssize_t n = is_socket_
                          ? ::send(fd_.get(), bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL)
                          : ::write(fd_.get(), bytes.data() + sent, bytes.size() - sent);
    if (n > 0) {
      sent += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK) {
      const int err = errno;
      if (sent > 0) out_of_step_ = true;
      return sys_error(is_disconnect(err) ? Errc::Disconnected : Errc::IoError, err, "write");
    }
    pollfd p{fd_.get(), POLLOUT, 0};
    ++calls_.polls;
    const int ready = poll_one(p, remaining_ms(deadline));
    if (ready == 0) {
      if (sent > 0) out_of_step_ = true;
      return make_error(Errc::Timeout, "the link did not take the telegram in time");
    }
    if (ready < 0 && errno != EINTR) return sys_error(Errc::IoError, errno, "poll");
    if (ready > 0 && (p.revents & (POLLERR | POLLHUP)) && !(p.revents & POLLOUT)) {
      return make_error(Errc::Disconnected, "the peer closed the link");
    }
  }
  return {};
}

Result<std::size_t> StreamLink::receive(std::span<std::uint8_t> out, Milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  bool polled = false;
  for (;;) {
    auto frame = in_.next();
    if (!frame) return frame.error();
    if (frame->has_value()) {
      const auto telegram = **frame;
      if (out.size() < telegram.size()) return make_error(Errc::BufferTooSmall);
      std::memcpy(out.data(), telegram.data(), telegram.size());
      return telegram.size();
    }
    if (in_.buffered() == 0 && !polled) {
      // Nothing of a reply is here yet: wait for it first, then read all that came in one
      // call (a read that finds nothing would be a system call for nothing).
      polled = true;
      pollfd first{fd_.get(), POLLIN, 0};
      const int wait = remaining_ms(deadline);
      ++calls_.polls;
      const int ready = poll_one(first, wait);
      if (ready == 0) return make_error(Errc::Timeout, "no reply in time");
      if (ready < 0 && errno != EINTR) return sys_error(Errc::IoError, errno, "poll");
    }
    auto room = in_.writable();
    ++calls_.reads;
    const ssize_t n = ::read(fd_.get(), room.data(), room.size());
    if (n > 0) {
      in_.commit(static_cast<std::size_t>(n));
      continue;
    }
    if (n == 0) {
      // A socket reads 0 only at its end. A terminal reads 0 when hung up (and, in some
      // modes, when nothing waits): ask poll which.
      pollfd hup{fd_.get(), POLLIN, 0};
      if (is_socket_ || (poll_one(hup, 0) > 0 && (hup.revents & POLLHUP))) {
        return make_error(Errc::Disconnected, "the peer closed the link");
      }
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK) {
      const int err = errno;
      return sys_error(is_disconnect(err) ? Errc::Disconnected : Errc::IoError, err, "read");
    }
    pollfd p{fd_.get(), POLLIN, 0};
    const int wait = remaining_ms(deadline);
    if (wait > 0) ++calls_.polls;
    const int ready = wait == 0 ? 0 : poll_one(p, wait);
    if (ready == 0) {
      return make_error(Errc::Timeout, in_.buffered() > 0 ? "only part of a reply arrived in time"
                                                          : "no reply in time");
    }
    if (ready < 0 && errno != EINTR) return sys_error(Errc::IoError, errno, "poll");
    if (ready > 0 && (p.revents & (POLLHUP | POLLERR)) && !(p.revents & POLLIN)) {
      return make_error(Errc::Disconnected, "the peer closed the link");
    }
  }
}

}  // namespace nxtloop::protocol
