// SPDX-License-Identifier: GPL-3.0-or-later
// The one string that names a brick wherever one is asked for (architecture.md):
//   usb | usb:<serial> | bt:<address> | bt:<adapter>/<address> | tty:<path> |
//   tcp:<host>:<port> | emu
// where a Bluetooth adapter is named as the kernel names it (hci1) or by its address.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <variant>

#include "protocol/result.hpp"

namespace nxtloop::protocol {

inline constexpr std::string_view kBrickSpecForms =
    "usb, usb:<serial>, bt:<address>, bt:<adapter>/<address>, tty:<path>, tcp:<host>:<port> or emu";

struct UsbSpec {
  std::string serial;  // normalized; empty for the first NXT found
  friend bool operator==(const UsbSpec&, const UsbSpec&) = default;
};
struct BluetoothSpec {
  std::string address;  // "00:16:53:0A:0B:0C", upper case
  // The local adapter the connection leaves from: "hci1", or its address (upper case);
  // empty: the one BlueZ picks (the first adapter that is up, hci0 on most machines).
  std::string adapter;
  friend bool operator==(const BluetoothSpec&, const BluetoothSpec&) = default;
};
struct TtySpec {
  std::string path;
  friend bool operator==(const TtySpec&, const TtySpec&) = default;
};
struct TcpSpec {
  std::string host;  // without brackets for IPv6
  std::uint16_t port = 0;
  friend bool operator==(const TcpSpec&, const TcpSpec&) = default;
};
struct EmulatorSpec {
  friend bool operator==(const EmulatorSpec&, const EmulatorSpec&) = default;
};

using BrickSpec = std::variant<UsbSpec, BluetoothSpec, TtySpec, TcpSpec, EmulatorSpec>;

// "hci1" (any case) or an adapter's address "00:1A:7D:DA:71:13".
bool valid_bt_adapter(std::string_view adapter);

// A malformed spec gives a message that shows the accepted forms.
Result<BrickSpec, std::string> parse_brick_spec(std::string_view text);

// The canonical text of a spec; parse_brick_spec(to_string(s)) == s.
std::string to_string(const BrickSpec& spec);

}  // namespace nxtloop::protocol
