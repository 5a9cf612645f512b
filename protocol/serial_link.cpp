// SPDX-License-Identifier: GPL-3.0-or-later
#include "protocol/serial_link.hpp"

#include <fcntl.h>
#include <termios.h>

#include <cerrno>
#include <string>

#include "protocol/stream_link.hpp"

namespace nxtloop::protocol {

Result<std::unique_ptr<Link>> open_serial(std::string_view path) {
  const std::string p{path};
  UniqueFd fd{::open(p.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC)};
  if (!fd.valid()) {
    const int err = errno;
    Error e = make_error(Errc::IoError, "cannot open the serial device");
    if (err == ENOENT || err == ENXIO || err == ENODEV) {
      e = make_error(Errc::NoDevice, "no such serial device: for Bluetooth, `rfcomm bind N "
                                     "<address>` creates /dev/rfcommN");
    } else if (err == EACCES || err == EPERM) {
      e = make_error(Errc::AccessDenied, "no permission to open the serial device: add yourself "
                                         "to the dialout group");
    }
    e.sys_code = err;
    return e;
  }
  termios tio{};
  if (::tcgetattr(fd.get(), &tio) != 0) {
    Error e = make_error(Errc::NotSupported, "not a terminal device (tty:) path");
    e.sys_code = errno;
    return e;
  }
  ::cfmakeraw(&tio);
  tio.c_cflag |= CLOCAL | CREAD;
  tio.c_cc[VMIN] = 1;  // with O_NONBLOCK: EAGAIN when nothing waits, 0 only on hangup
  tio.c_cc[VTIME] = 0;
  ::cfsetispeed(&tio, B115200);
  ::cfsetospeed(&tio, B115200);
  if (::tcsetattr(fd.get(), TCSANOW, &tio) != 0) {
    Error e = make_error(Errc::IoError, "cannot put the serial device in raw mode");
    e.sys_code = errno;
    return e;
  }
  ::tcflush(fd.get(), TCIOFLUSH);
  return std::unique_ptr<Link>{std::make_unique<StreamLink>(std::move(fd), "tty:" + p)};
}

}  // namespace nxtloop::protocol
