// SPDX-License-Identifier: GPL-3.0-or-later
// Bluetooth with BlueZ: an RFCOMM socket to channel 1 of a paired brick (protocol/README.md
// section 5), from the adapter the caller names; the stream itself is a StreamLink. And
// the machine's adapters (the kernel's HCI device list).
//
// One adapter holds at most 7 active connections (a Bluetooth piconet: one master, seven
// active slaves), so a classroom of more Bluetooth robots spreads them over adapters:
// `bt:hci1/00:16:53:0A:0B:0C` binds the socket to hci1's address before it connects, as
// `rfcomm -i hci1 connect` does.
#pragma once

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "protocol/link.hpp"
#include "protocol/unique_fd.hpp"

namespace nxtloop::protocol {

inline constexpr std::uint8_t kNxtRfcommChannel = 1;
inline constexpr int kMaxConnectionsPerAdapter = 7;

struct BluetoothAdapter {
  std::string name;     // "hci0"
  std::string address;  // "00:1A:7D:DA:71:13"
  bool up = false;
};

// The system calls behind open_rfcomm and list_bluetooth_adapters, so that tests can play
// the kernel (a machine without Bluetooth, or with adapters it does not have).
class BluetoothSystem {
 public:
  virtual ~BluetoothSystem() = default;
  // socket(AF_BLUETOOTH, SOCK_STREAM, BTPROTO_RFCOMM): a descriptor, or -1 with errno set.
  virtual int rfcomm_socket() = 0;
  // bind to a local adapter's address (channel 0: any): 0, or -1 with errno set.
  virtual int bind(int fd, const std::string& adapter_address) = 0;
  virtual Result<void> connect(const UniqueFd& fd, const std::string& brick_address, Milliseconds timeout) = 0;
  virtual Result<std::vector<BluetoothAdapter>> adapters() = 0;
};
BluetoothSystem& kernel_bluetooth();

// address: "00:16:53:0A:0B:0C"; adapter: "", "hciN" or an adapter's address. A machine with
// no Bluetooth stack gives NotSupported; an adapter it does not have, NoDevice; a brick that
// does not answer within connect_timeout, Timeout.
Result<std::unique_ptr<Link>> open_rfcomm(std::string_view address, Milliseconds connect_timeout);
Result<std::unique_ptr<Link>> open_rfcomm(std::string_view address, std::string_view adapter,
                                          Milliseconds connect_timeout, BluetoothSystem& system = kernel_bluetooth());

// The machine's adapters, by the kernel's HCI device list (HCIGETDEVLIST, HCIGETDEVINFO).
Result<std::vector<BluetoothAdapter>> list_bluetooth_adapters(BluetoothSystem& system = kernel_bluetooth());

}  // namespace nxtloop::protocol
