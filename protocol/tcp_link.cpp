// SPDX-License-Identifier: GPL-3.0-or-later
#include "protocol/tcp_link.hpp"

#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/socket.h>

#include <cerrno>
#include <string>

#include "protocol/socket_connect.hpp"
#include "protocol/stream_link.hpp"

namespace nxtloop::protocol {

Result<std::unique_ptr<Link>> open_tcp(std::string_view host, std::uint16_t port,
                                       Milliseconds connect_timeout) {
  const std::string h{host};
  const std::string service = std::to_string(port);
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* found = nullptr;
  if (::getaddrinfo(h.c_str(), service.c_str(), &hints, &found) != 0 || found == nullptr) {
    return make_error(Errc::NoDevice, "cannot resolve the host name");
  }
  std::unique_ptr<addrinfo, decltype(&::freeaddrinfo)> list{found, &::freeaddrinfo};
  Error last = make_error(Errc::ConnectFailed);
  for (const addrinfo* ai = found; ai != nullptr; ai = ai->ai_next) {
    UniqueFd fd{::socket(ai->ai_family, ai->ai_socktype | SOCK_CLOEXEC, ai->ai_protocol)};
    if (!fd.valid()) {
      last.sys_code = errno;
      continue;
    }
    auto connected = connect_with_timeout(fd, ai->ai_addr, ai->ai_addrlen, connect_timeout);
    if (!connected) {
      last = connected.error();
      if (last.code == Errc::ConnectFailed) last.detail = "nothing accepted the connection: is nxtemu listening there?";
      continue;
    }
    const int one = 1;
    ::setsockopt(fd.get(), IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    const bool v6 = h.find(':') != std::string::npos;
    return std::unique_ptr<Link>{std::make_unique<StreamLink>(
        std::move(fd), "tcp:" + (v6 ? "[" + h + "]" : h) + ":" + service)};
  }
  return last;
}

}  // namespace nxtloop::protocol
