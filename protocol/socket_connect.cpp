// SPDX-License-Identifier: GPL-3.0-or-later
#include "protocol/socket_connect.hpp"

#include <fcntl.h>
#include <poll.h>

#include <cerrno>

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
    ready = ::poll(&p, 1, static_cast<int>(timeout.count()));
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

}  // namespace nxtloop::protocol
