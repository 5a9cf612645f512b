// SPDX-License-Identifier: GPL-3.0-or-later
#include "protocol/rfcomm_link.hpp"

#include <bluetooth/bluetooth.h>
#include <bluetooth/rfcomm.h>
#include <sys/socket.h>

#include <cerrno>
#include <string>

#include "protocol/socket_connect.hpp"
#include "protocol/stream_link.hpp"

namespace nxtloop::protocol {

Result<std::unique_ptr<Link>> open_rfcomm(std::string_view address, Milliseconds connect_timeout) {
  const std::string addr{address};
  sockaddr_rc remote{};
  remote.rc_family = AF_BLUETOOTH;
  remote.rc_channel = kNxtRfcommChannel;
  if (addr.size() != 17 || ::str2ba(addr.c_str(), &remote.rc_bdaddr) != 0) {
    return make_error(Errc::InvalidArgument, "a Bluetooth address looks like 00:16:53:0A:0B:0C");
  }
  UniqueFd fd{::socket(AF_BLUETOOTH, SOCK_STREAM | SOCK_CLOEXEC, BTPROTO_RFCOMM)};
  if (!fd.valid()) {
    const int err = errno;
    Error e = make_error(err == EAFNOSUPPORT || err == EPROTONOSUPPORT ? Errc::NotSupported
                                                                         : Errc::IoError,
                         err == EAFNOSUPPORT || err == EPROTONOSUPPORT
                             ? "Bluetooth is not available on this machine: the kernel has no "
                               "Bluetooth (AF_BLUETOOTH) support; use usb, or tty:/dev/rfcommN on "
                               "a machine with BlueZ"
                             : "cannot create an RFCOMM socket");
    e.sys_code = err;
    return e;
  }
  auto connected = connect_with_timeout(fd, reinterpret_cast<const sockaddr*>(&remote),
                                        sizeof remote, connect_timeout);
  if (!connected) {
    Error e = connected.error();
    if (e.code == Errc::Timeout) {
      e.detail = "the brick did not accept the RFCOMM connection in time: is it on, paired "
                 "(PIN 1234) and in range?";
    } else {
      e.detail = "the brick refused the RFCOMM connection: is it on, paired (PIN 1234) and not "
                 "connected to another host?";
    }
    return e;
  }
  return std::unique_ptr<Link>{std::make_unique<StreamLink>(std::move(fd), "bt:" + addr)};
}

}  // namespace nxtloop::protocol
