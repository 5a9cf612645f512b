// SPDX-License-Identifier: GPL-3.0-or-later
#include "protocol/socket_connect.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>

#include "protocol/fiber_loop.hpp"

#include <fmt/format.h>

#include <cerrno>
#include <cstring>

namespace nxtloop::protocol {

Result<void> connect_with_timeout(const UniqueFd& fd, const sockaddr* address, socklen_t size,
                                  Milliseconds timeout) {
  const int flags = ::fcntl(fd.get(), F_GETFL);
  if (flags >= 0) ::fcntl(fd.get(), F_SETFL, flags | O_NONBLOCK);
  if (::connect(fd.get(), address, size) == 0) return {};
  if (errno != EINPROGRESS && errno != EINTR) {
    Error e = make_error(Errc::ConnectFailed);
    e.sys_code = errno;
    return e;
  }
  pollfd p{fd.get(), POLLOUT, 0};
  int ready = 0;
  do {
    ready = poll_one(p, static_cast<int>(timeout.count()));
  } while (ready < 0 && errno == EINTR);
  if (ready == 0) return make_error(Errc::Timeout, "the connection was not accepted in time");
  int err = 0;
  socklen_t len = sizeof err;
  if (ready < 0 || ::getsockopt(fd.get(), SOL_SOCKET, SO_ERROR, &err, &len) != 0) err = errno;
  if (err != 0) {
    Error e = make_error(Errc::ConnectFailed);
    e.sys_code = err;
    return e;
  }
  return {};
}

Result<ListeningSocket, std::string> listen_tcp(const std::string& host, std::uint16_t port, int backlog) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
  addrinfo* found = nullptr;
  const std::string service = std::to_string(port);
  if (const int rc = ::getaddrinfo(host.empty() ? nullptr : host.c_str(), service.c_str(), &hints, &found); rc != 0) {
    return fmt::format("cannot resolve {}: {}", host, ::gai_strerror(rc));
  }
  std::string why = "no address";
  ListeningSocket out;
  for (auto* a = found; a != nullptr && !out.fd.valid(); a = a->ai_next) {
    UniqueFd fd{::socket(a->ai_family, a->ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, a->ai_protocol)};
    const int one = 1;
    if (fd.valid()) ::setsockopt(fd.get(), SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    if (fd.valid() && ::bind(fd.get(), a->ai_addr, a->ai_addrlen) == 0 && ::listen(fd.get(), backlog) == 0) {
      out.fd = std::move(fd);
    } else {
      why = std::strerror(errno);
    }
  }
  ::freeaddrinfo(found);
  if (!out.fd.valid()) return fmt::format("cannot listen on {}:{}: {}", host, port, why);
  socklen_t len = sizeof out.address;
  ::getsockname(out.fd.get(), reinterpret_cast<sockaddr*>(&out.address), &len);
  out.port = out.address.ss_family == AF_INET6 ? ntohs(reinterpret_cast<const sockaddr_in6*>(&out.address)->sin6_port)
                                               : ntohs(reinterpret_cast<const sockaddr_in*>(&out.address)->sin_port);
  return out;
}

}  // namespace nxtloop::protocol
