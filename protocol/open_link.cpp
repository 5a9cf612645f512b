// SPDX-License-Identifier: GPL-3.0-or-later
#include "protocol/open_link.hpp"

#include "protocol/rfcomm_link.hpp"
#include "protocol/serial_link.hpp"
#include "protocol/tcp_link.hpp"
#include "protocol/usb_link.hpp"

namespace nxtloop::protocol {

Result<std::unique_ptr<Link>> open_link(const BrickSpec& spec, const LinkOptions& options) {
  struct Visitor {
    const LinkOptions& options;
    Result<std::unique_ptr<Link>> operator()(const UsbSpec& s) const { return open_usb(s.serial); }
    Result<std::unique_ptr<Link>> operator()(const BluetoothSpec& s) const {
      return open_rfcomm(s.address, s.adapter, options.connect_timeout);
    }
    Result<std::unique_ptr<Link>> operator()(const TtySpec& s) const { return open_serial(s.path); }
    Result<std::unique_ptr<Link>> operator()(const TcpSpec& s) const {
      return open_tcp(s.host, s.port, options.connect_timeout);
    }
    Result<std::unique_ptr<Link>> operator()(const EmulatorSpec&) const {
      return make_error(Errc::NotSupported, "the emulated brick is created by its owner, not opened as a link");
    }
  };
  return std::visit(Visitor{options}, spec);
}

}  // namespace nxtloop::protocol
