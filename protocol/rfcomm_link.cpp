// SPDX-License-Identifier: GPL-3.0-or-later
#include "protocol/rfcomm_link.hpp"

#include <bluetooth/bluetooth.h>
#include <bluetooth/hci.h>
#include <bluetooth/rfcomm.h>
#include <sys/ioctl.h>
#include <sys/socket.h>

#include <cerrno>
#include <string>

#include "protocol/socket_connect.hpp"
#include "protocol/stream_link.hpp"

namespace nxtloop::protocol {
namespace {

Error no_bluetooth(int err) {
  Error e = make_error(Errc::NotSupported,
                       "Bluetooth is not available on this machine: the kernel has no Bluetooth (AF_BLUETOOTH) "
                       "support; use usb, or tty:/dev/rfcommN on a machine with BlueZ");
  e.sys_code = err;
  return e;
}

bool is_address(std::string_view s) {
  bdaddr_t b;
  return s.size() == 17 && ::str2ba(std::string{s}.c_str(), &b) == 0;
}

class KernelBluetooth final : public BluetoothSystem {
 public:
  int rfcomm_socket() override { return ::socket(AF_BLUETOOTH, SOCK_STREAM | SOCK_CLOEXEC, BTPROTO_RFCOMM); }
  int bind(int fd, const std::string& adapter_address) override {
    sockaddr_rc local{};
    local.rc_family = AF_BLUETOOTH;
    local.rc_channel = 0;
    if (::str2ba(adapter_address.c_str(), &local.rc_bdaddr) != 0) {
      errno = EINVAL;
      return -1;
    }
    return ::bind(fd, reinterpret_cast<const sockaddr*>(&local), sizeof local);
  }
  Result<void> connect(const UniqueFd& fd, const std::string& brick_address, Milliseconds timeout) override {
    sockaddr_rc remote{};
    remote.rc_family = AF_BLUETOOTH;
    remote.rc_channel = kNxtRfcommChannel;
    ::str2ba(brick_address.c_str(), &remote.rc_bdaddr);
    return connect_with_timeout(fd, reinterpret_cast<const sockaddr*>(&remote), sizeof remote, timeout);
  }
  Result<std::vector<BluetoothAdapter>> adapters() override {
    UniqueFd hci{::socket(AF_BLUETOOTH, SOCK_RAW | SOCK_CLOEXEC, BTPROTO_HCI)};
    if (!hci.valid()) {
      const int err = errno;
      if (err == EAFNOSUPPORT || err == EPROTONOSUPPORT) return no_bluetooth(err);
      Error e = make_error(Errc::IoError, "cannot open an HCI socket to list the Bluetooth adapters");
      e.sys_code = err;
      return e;
    }
    std::vector<unsigned char> buffer(sizeof(hci_dev_list_req) + HCI_MAX_DEV * sizeof(hci_dev_req));
    auto* list = reinterpret_cast<hci_dev_list_req*>(buffer.data());
    list->dev_num = HCI_MAX_DEV;
    if (::ioctl(hci.get(), HCIGETDEVLIST, list) < 0) {
      Error e = make_error(Errc::IoError, "the kernel did not give its Bluetooth adapters (HCIGETDEVLIST)");
      e.sys_code = errno;
      return e;
    }
    std::vector<BluetoothAdapter> out;
    for (int i = 0; i < list->dev_num; ++i) {
      hci_dev_info info{};
      info.dev_id = list->dev_req[i].dev_id;
      if (::ioctl(hci.get(), HCIGETDEVINFO, &info) < 0) continue;
      char address[18] = {};
      ::ba2str(&info.bdaddr, address);
      out.push_back(BluetoothAdapter{info.name, address, (info.flags & (1u << HCI_UP)) != 0});
    }
    return out;
  }
};

}  // namespace

BluetoothSystem& kernel_bluetooth() {
  static KernelBluetooth system;
  return system;
}

Result<std::vector<BluetoothAdapter>> list_bluetooth_adapters(BluetoothSystem& system) { return system.adapters(); }

Result<std::unique_ptr<Link>> open_rfcomm(std::string_view address, Milliseconds connect_timeout) {
  return open_rfcomm(address, "", connect_timeout);
}

Result<std::unique_ptr<Link>> open_rfcomm(std::string_view address, std::string_view adapter,
                                          Milliseconds connect_timeout, BluetoothSystem& system) {
  const std::string addr{address};
  if (!is_address(addr)) return make_error(Errc::InvalidArgument, "a Bluetooth address looks like 00:16:53:0A:0B:0C");
  // The adapter's address: as given, or the named adapter's from the kernel's list.
  std::string local;
  if (!adapter.empty()) {
    if (is_address(adapter)) {
      local = std::string{adapter};
    } else {
      auto list = system.adapters();
      if (!list) return list.error();
      for (const auto& a : *list) {
        if (a.name != adapter) continue;
        if (!a.up) {
          return make_error(Errc::NoDevice, "the Bluetooth adapter named is down: bring it up (bluetoothctl "
                                            "power on, or hciconfig hciN up)");
        }
        local = a.address;
      }
      if (local.empty()) {
        return make_error(Errc::NoDevice, "no Bluetooth adapter of that name on this machine (nxtloop adapters "
                                          "lists them)");
      }
    }
  }
  UniqueFd fd{system.rfcomm_socket()};
  if (!fd.valid()) {
    const int err = errno;
    if (err == EAFNOSUPPORT || err == EPROTONOSUPPORT) return no_bluetooth(err);
    Error e = make_error(Errc::IoError, "cannot create an RFCOMM socket");
    e.sys_code = err;
    return e;
  }
  if (!local.empty() && system.bind(fd.get(), local) != 0) {
    const int err = errno;
    Error e = make_error(err == EADDRNOTAVAIL ? Errc::NoDevice : Errc::IoError,
                         err == EADDRNOTAVAIL ? "no Bluetooth adapter has the address named (nxtloop adapters lists them)"
                                              : "cannot bind the RFCOMM socket to the adapter named");
    e.sys_code = err;
    return e;
  }
  auto connected = system.connect(fd, addr, connect_timeout);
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
  const std::string name = "bt:" + (adapter.empty() ? std::string{} : std::string{adapter} + "/") + addr;
  return std::unique_ptr<Link>{std::make_unique<StreamLink>(std::move(fd), name)};
}

}  // namespace nxtloop::protocol
