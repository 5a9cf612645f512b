// SPDX-License-Identifier: GPL-3.0-or-later
#include "protocol/brick_spec.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <charconv>

#include "protocol/usb_link.hpp"

namespace nxtloop::protocol {
namespace {

std::string bad(std::string_view text, std::string_view why) {
  return fmt::format("bad brick '{}': {}; a brick is one of {}", text, why, kBrickSpecForms);
}

bool is_hex(char c) { return std::isxdigit(static_cast<unsigned char>(c)) != 0; }

// "00:16:53:0A:0B:0C": six pairs of hex digits.
bool valid_bt_address(std::string_view a) {
  if (a.size() != 17) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (i % 3 == 2 ? a[i] != ':' : !is_hex(a[i])) return false;
  }
  return true;
}

}  // namespace

bool valid_bt_adapter(std::string_view a) {
  if (valid_bt_address(a)) return true;
  if (a.size() < 4 || a.size() > 6) return false;
  std::string lower{a.substr(0, 3)};
  for (auto& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return lower == "hci" && std::all_of(a.begin() + 3, a.end(), [](char c) { return std::isdigit(static_cast<unsigned char>(c)); });
}

Result<BrickSpec, std::string> parse_brick_spec(std::string_view text) {
  if (text == "emu") return BrickSpec{EmulatorSpec{}};
  if (text == "usb") return BrickSpec{UsbSpec{}};
  const auto colon = text.find(':');
  if (colon == std::string_view::npos) return bad(text, "unknown kind");
  const auto kind = text.substr(0, colon);
  const auto rest = text.substr(colon + 1);
  if (rest.empty()) return bad(text, "nothing after the colon");
  if (kind == "usb") {
    std::string serial;
    for (char c : rest) {
      if (c != ':') serial.push_back(static_cast<char>(std::toupper(static_cast<unsigned char>(c))));
    }
    if (serial.empty() || serial.size() > 32 ||
        !std::all_of(serial.begin(), serial.end(), [](char c) { return std::isalnum(static_cast<unsigned char>(c)); })) {
      return bad(text, "a USB serial number is letters and digits, e.g. usb:0016530A0B0C");
    }
    return BrickSpec{UsbSpec{serial}};
  }
  if (kind == "bt") {
    std::string adapter;
    std::string_view remote = rest;
    if (const auto slash = rest.find('/'); slash != std::string_view::npos) {
      adapter = std::string{rest.substr(0, slash)};
      remote = rest.substr(slash + 1);
      for (auto& c : adapter) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
      if (!valid_bt_adapter(adapter)) {
        return bad(text, "an adapter is hciN or its address, as in bt:hci1/00:16:53:0A:0B:0C");
      }
      if (adapter.rfind("HCI", 0) == 0) adapter = "hci" + adapter.substr(3);
    }
    if (!valid_bt_address(remote)) return bad(text, "a Bluetooth address looks like 00:16:53:0A:0B:0C");
    std::string address{remote};
    for (auto& c : address) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    return BrickSpec{BluetoothSpec{address, adapter}};
  }
  if (kind == "tty") return BrickSpec{TtySpec{std::string{rest}}};
  if (kind == "tcp") {
    const auto port_colon = rest.rfind(':');
    if (port_colon == std::string_view::npos || port_colon == 0) {
      return bad(text, "tcp needs a host and a port, e.g. tcp:127.0.0.1:9000 or tcp:[::1]:9000");
    }
    auto host = rest.substr(0, port_colon);
    const auto port_text = rest.substr(port_colon + 1);
    if (host.front() == '[') {
      if (host.size() < 3 || host.back() != ']') return bad(text, "unbalanced brackets around the IPv6 address");
      host = host.substr(1, host.size() - 2);
    } else if (host.find(':') != std::string_view::npos) {
      return bad(text, "put an IPv6 address in brackets, e.g. tcp:[::1]:9000");
    }
    unsigned port = 0;
    const auto [end, ec] = std::from_chars(port_text.data(), port_text.data() + port_text.size(), port);
    if (ec != std::errc{} || end != port_text.data() + port_text.size() || port == 0 || port > 65535) {
      return bad(text, "the port is a number from 1 to 65535");
    }
    return BrickSpec{TcpSpec{std::string{host}, static_cast<std::uint16_t>(port)}};
  }
  return bad(text, "unknown kind");
}

std::string to_string(const BrickSpec& spec) {
  struct Visitor {
    std::string operator()(const UsbSpec& s) const { return s.serial.empty() ? "usb" : "usb:" + s.serial; }
    std::string operator()(const BluetoothSpec& s) const {
      return "bt:" + (s.adapter.empty() ? std::string{} : s.adapter + "/") + s.address;
    }
    std::string operator()(const TtySpec& s) const { return "tty:" + s.path; }
    std::string operator()(const TcpSpec& s) const {
      const bool v6 = s.host.find(':') != std::string::npos;
      return fmt::format("tcp:{}{}{}:{}", v6 ? "[" : "", s.host, v6 ? "]" : "", s.port);
    }
    std::string operator()(const EmulatorSpec&) const { return "emu"; }
  };
  return std::visit(Visitor{}, spec);
}

}  // namespace nxtloop::protocol
