// SPDX-License-Identifier: GPL-3.0-or-later
#include "sim/stream_server.hpp"

#include "protocol/socket_connect.hpp"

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
  auto listening = protocol::listen_tcp(host, port, 4);
  if (!listening) return listening.error();
  TcpEndpoint t;
  t.fd_ = std::move(listening->fd);
  const sockaddr_storage& ss = listening->address;
  char name[INET6_ADDRSTRLEN] = {};
  const std::uint16_t bound = listening->port;
  if (ss.ss_family == AF_INET6) {
    ::inet_ntop(AF_INET6, &reinterpret_cast<const sockaddr_in6*>(&ss)->sin6_addr, name, sizeof name);
    t.address_ = fmt::format("[{}]:{}", name, bound);
  } else {
    ::inet_ntop(AF_INET, &reinterpret_cast<const sockaddr_in*>(&ss)->sin_addr, name, sizeof name);
    t.address_ = fmt::format("{}:{}", name, bound);
  }
  return t;
}

// ---- serving ---------------------------------------------------------------------------

namespace {

// One client's stream: telegrams in, replies out when due, in order, and between them what
// the running program pushes (the helper's frames), when each is due. While the session
// lasts a host is on the brick's Bluetooth stream.
class Session {
 public:
  Session(BrickServer& server, int fd, Clock& clock)
      : server_(server), fd_(fd), clock_(clock), log_(logging::get("sim.stream")) {
    server_.set_program_stream(true);
  }
  ~Session() { server_.set_program_stream(false); }
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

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
    for (;;) {
      // The earlier of the next reply and the next pushed frame, if it is due.
      const PushedTelegram* push = server_.next_push();
      const bool reply_due = !out_.empty() && out_.front().due <= now;
      const bool push_due = push != nullptr && push->due <= now;
      if (push_due && (!reply_due || push->due < out_.front().due)) {
        PushedTelegram p;
        server_.take_push(p);
        std::array<std::uint8_t, protocol::kMaxFrameSize> frame{};
        const auto size = protocol::frame_telegram(p.telegram.view(), frame);
        if (size) write_all(frame.data(), *size, "a pushed frame", /*quiet=*/true);
      } else if (reply_due) {
        const auto& o = out_.front();
        write_all(o.frame.data(), o.size, "a reply");
        out_.pop_front();
      } else {
        break;
      }
    }
  }

  // Milliseconds to the next due reply or pushed frame, at most the physics tick; while the
  // helper runs, at most 2 ms, so that its frames are found soon after they are written.
  int timeout_ms() const {
    long cap = server_.brick().program_kind() == EmulatedBrick::ProgramKind::Helper ? 2 : 10;
    long left = cap;
    if (!out_.empty()) {
      left = std::min<long>(left, std::chrono::ceil<std::chrono::milliseconds>(out_.front().due - clock_.now()).count());
    }
    if (const auto* push = server_.next_push()) {
      left = std::min<long>(left, std::chrono::ceil<std::chrono::milliseconds>(push->due - clock_.now()).count());
    }
    return static_cast<int>(std::clamp<long>(left, 0, cap));
  }

 private:
  // Writes one whole frame. When the client does not read and nothing of the frame fits,
  // the frame is dropped whole (the stream stays in step); a frame begun is finished,
  // waiting up to 100 ms for room. Pushed frames nobody reads (a pty with no client, while
  // the helper runs on) are dropped quietly (debug).
  void write_all(const std::uint8_t* data, std::size_t size, const char* what, bool quiet = false) {
    std::size_t done = 0;
    int waits = 0;
    while (done < size) {
      const ssize_t n = ::write(fd_, data + done, size - done);
      if (n > 0) {
        done += static_cast<std::size_t>(n);
      } else if (n < 0 && errno == EINTR) {
        continue;
      } else if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK) && done > 0 && waits < 10) {
        ++waits;
        pollfd p{fd_, POLLOUT, 0};
        ::poll(&p, 1, 10);
      } else {
        log_->log(quiet ? spdlog::level::debug : spdlog::level::warn,
                  "{} could not be written ({}); the client is not reading", what,
                  n < 0 ? std::strerror(errno) : "no room");
        break;
      }
    }
  }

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
