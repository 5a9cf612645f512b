// SPDX-License-Identifier: GPL-3.0-or-later
#include "sim/stream_server.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <fmt/format.h>
#include <netdb.h>
#include <poll.h>
#include <stdlib.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <deque>

#include "protocol/framing.hpp"
#include "protocol/logging.hpp"

namespace nxtloop::sim {

using protocol::Clock;
using protocol::UniqueFd;

// ---- endpoints -------------------------------------------------------------------------

Result<PtyEndpoint, std::string> PtyEndpoint::create(const std::string& link_path) {
  PtyEndpoint p;
  p.master_.reset(::posix_openpt(O_RDWR | O_NOCTTY | O_CLOEXEC | O_NONBLOCK));
  if (!p.master_.valid() || ::grantpt(p.master_.get()) != 0 || ::unlockpt(p.master_.get()) != 0) {
    return fmt::format("cannot create a pseudo-terminal: {}", std::strerror(errno));
  }
  const char* slave = ::ptsname(p.master_.get());
  if (slave == nullptr) return fmt::format("cannot name the pseudo-terminal: {}", std::strerror(errno));
  p.slave_path_ = slave;
  p.slave_.reset(::open(slave, O_RDWR | O_NOCTTY | O_CLOEXEC));
  if (!p.slave_.valid()) return fmt::format("cannot open {}: {}", slave, std::strerror(errno));
  // Raw from the start, as a client of /dev/rfcommN would set it.
  termios tio{};
  if (::tcgetattr(p.slave_.get(), &tio) == 0) {
    ::cfmakeraw(&tio);
    ::tcsetattr(p.slave_.get(), TCSANOW, &tio);
  }
  struct stat st {};
  if (::lstat(link_path.c_str(), &st) == 0) {
    if (!S_ISLNK(st.st_mode)) return fmt::format("{} exists and is not a symlink: not replacing it", link_path);
    ::unlink(link_path.c_str());
  }
  if (::symlink(slave, link_path.c_str()) != 0) {
    return fmt::format("cannot create the symlink {}: {}", link_path, std::strerror(errno));
  }
  p.link_path_ = link_path;
  return p;
}

PtyEndpoint::PtyEndpoint(PtyEndpoint&& o) noexcept
    : master_(std::move(o.master_)),
      slave_(std::move(o.slave_)),
      slave_path_(std::move(o.slave_path_)),
      link_path_(std::exchange(o.link_path_, std::string{})) {}

PtyEndpoint::~PtyEndpoint() {
  if (!link_path_.empty()) ::unlink(link_path_.c_str());
}

Result<TcpEndpoint, std::string> TcpEndpoint::listen(const std::string& host, std::uint16_t port) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
  addrinfo* found = nullptr;
  const std::string service = std::to_string(port);
  if (const int rc = ::getaddrinfo(host.c_str(), service.c_str(), &hints, &found); rc != 0) {
    return fmt::format("cannot resolve {}: {}", host, ::gai_strerror(rc));
  }
  std::unique_ptr<addrinfo, decltype(&::freeaddrinfo)> list{found, &::freeaddrinfo};
  TcpEndpoint t;
  t.fd_.reset(::socket(found->ai_family, found->ai_socktype | SOCK_CLOEXEC | SOCK_NONBLOCK, 0));
  const int one = 1;
  ::setsockopt(t.fd_.get(), SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  if (!t.fd_.valid() || ::bind(t.fd_.get(), found->ai_addr, found->ai_addrlen) != 0 ||
      ::listen(t.fd_.get(), 4) != 0) {
    return fmt::format("cannot listen on {}:{}: {}", host, port, std::strerror(errno));
  }
  sockaddr_storage ss{};
  socklen_t len = sizeof ss;
  ::getsockname(t.fd_.get(), reinterpret_cast<sockaddr*>(&ss), &len);
  char name[INET6_ADDRSTRLEN] = {};
  std::uint16_t bound = 0;
  if (ss.ss_family == AF_INET6) {
    const auto* a = reinterpret_cast<sockaddr_in6*>(&ss);
    ::inet_ntop(AF_INET6, &a->sin6_addr, name, sizeof name);
    bound = ntohs(a->sin6_port);
    t.address_ = fmt::format("[{}]:{}", name, bound);
  } else {
    const auto* a = reinterpret_cast<sockaddr_in*>(&ss);
    ::inet_ntop(AF_INET, &a->sin_addr, name, sizeof name);
    bound = ntohs(a->sin_port);
    t.address_ = fmt::format("{}:{}", name, bound);
  }
  return t;
}

// ---- serving ---------------------------------------------------------------------------

namespace {

// One client's stream: telegrams in, replies out when due, in order.
class Session {
 public:
  Session(BrickServer& server, int fd, Clock& clock)
      : server_(server), fd_(fd), clock_(clock), log_(logging::get("sim.stream")) {}

  enum class State { Open, PeerClosed, Dropped };

  State on_readable() {
    for (;;) {
      auto room = in_.writable();
      const ssize_t n = ::read(fd_, room.data(), room.size());
      if (n == 0) return State::PeerClosed;
      if (n < 0) {
        if (errno == EINTR) continue;
        if (errno == EAGAIN || errno == EWOULDBLOCK) return State::Open;
        return State::PeerClosed;
      }
      in_.commit(static_cast<std::size_t>(n));
      for (;;) {
        auto frame = in_.next();
        if (!frame) {
          // Out of step: a brick would be lost too; drop what is buffered and start afresh.
          log_->warn("{}", frame.error().message());
          in_.reset();
          break;
        }
        if (!frame->has_value()) break;
        auto outcome = server_.handle(**frame, clock_.now());
        if (outcome.reply.size > 0) {
          Outgoing o;
          o.due = std::max(outcome.due, last_due_);
          last_due_ = o.due;
          o.size = *protocol::frame_telegram(outcome.reply.view(), o.frame);
          out_.push_back(o);
        }
        if (outcome.disconnect) return State::Dropped;
      }
    }
  }

  void flush_due() {
    const auto now = clock_.now();
    while (!out_.empty() && out_.front().due <= now) {
      const auto& o = out_.front();
      std::size_t done = 0;
      while (done < o.size) {
        const ssize_t n = ::write(fd_, o.frame.data() + done, o.size - done);
        if (n > 0) {
          done += static_cast<std::size_t>(n);
        } else if (n < 0 && errno == EINTR) {
          continue;
        } else {
          log_->warn("a reply could not be written ({}); the client is not reading", std::strerror(errno));
          break;
        }
      }
      out_.pop_front();
    }
  }

  // Milliseconds to the next due reply, at most the physics tick.
  int timeout_ms() const {
    if (out_.empty()) return 10;
    const auto left = std::chrono::ceil<std::chrono::milliseconds>(out_.front().due - clock_.now()).count();
    return static_cast<int>(std::clamp<long>(left, 0, 10));
  }

 private:
  struct Outgoing {
    Clock::time_point due{};
    std::array<std::uint8_t, protocol::kMaxFrameSize> frame{};
    std::size_t size = 0;
  };
  BrickServer& server_;
  int fd_;
  Clock& clock_;
  std::shared_ptr<spdlog::logger> log_;
  protocol::FrameReassembler in_;
  std::deque<Outgoing> out_;
  Clock::time_point last_due_{};
};

std::string dropped(BrickServer& server) { return fmt::format("link dropped: {}", server.drop_reason()); }

}  // namespace

std::string serve_stream(BrickServer& server, int fd, Clock& clock, const std::atomic<bool>& stop) {
  // The session reads until the descriptor has nothing more: it must not block.
  if (const int flags = ::fcntl(fd, F_GETFL); flags >= 0) ::fcntl(fd, F_SETFL, flags | O_NONBLOCK);
  Session session{server, fd, clock};
  while (!stop) {
    if (!server.advance_to(clock.now())) return dropped(server);
    session.flush_due();
    pollfd p{fd, POLLIN, 0};
    const int ready = ::poll(&p, 1, session.timeout_ms());
    if (ready > 0 && (p.revents & (POLLIN | POLLHUP))) {
      const auto state = session.on_readable();
      if (state == Session::State::Dropped) return dropped(server);
      if (state == Session::State::PeerClosed) return "the client closed the link";
    }
  }
  return "stopped";
}

std::string serve_pty(BrickServer& server, const PtyEndpoint& pty, Clock& clock, const std::atomic<bool>& stop) {
  // nxtemu holds the slave open, so the master never reads an end: clients come and go.
  return serve_stream(server, pty.master(), clock, stop);
}

std::string serve_tcp(BrickServer& server, const TcpEndpoint& tcp, Clock& clock, const std::atomic<bool>& stop) {
  auto log = logging::get("sim.stream");
  UniqueFd client;
  std::unique_ptr<Session> session;
  while (!stop) {
    if (!server.advance_to(clock.now())) return dropped(server);
    if (session) session->flush_due();
    pollfd p[2] = {{tcp.fd(), POLLIN, 0}, {client.get(), POLLIN, 0}};
    const int ready = ::poll(p, client.valid() ? 2 : 1, session ? session->timeout_ms() : 10);
    if (ready <= 0) continue;
    if (p[0].revents & POLLIN) {
      UniqueFd incoming{::accept4(tcp.fd(), nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK)};
      if (incoming.valid() && client.valid()) {
        log->warn("a second client was turned away: the brick takes one connection at a time");
      } else if (incoming.valid()) {
        client = std::move(incoming);
        session = std::make_unique<Session>(server, client.get(), clock);
        log->info("client connected");
      }
    }
    if (client.valid() && (p[1].revents & (POLLIN | POLLHUP | POLLERR))) {
      const auto state = session->on_readable();
      if (state == Session::State::Dropped) return dropped(server);
      if (state == Session::State::PeerClosed) {
        log->info("client disconnected");
        session.reset();
        client.reset();
      }
    }
  }
  return "stopped";
}

}  // namespace nxtloop::sim
