// SPDX-License-Identifier: GPL-3.0-or-later
// A scripted I2C peer for the compass driver's tests: answers SETINPUTMODE, LSWRITE,
// LSGETSTATUS and LSREAD for a register-mapped device on input port 0, with a configurable
// number of "pending" answers per transaction, bus errors and a wrong device.
#pragma once

#include <array>

#include "protocol/codec.hpp"
#include "tests/support/scripted_link.hpp"

namespace nxtloop::testing {

struct FakeI2cBrick {
  std::array<std::uint8_t, 256> registers{};
  std::uint8_t device_address = 0x02;
  int pending_answers = 2;  // 0x20 this many times per transaction before the data
  bool bus_error = false;   // every transaction ends in 0xDD
  bool calibration_fails = false;

  protocol::SensorType port_type = protocol::SensorType::NoSensor;
  bool transaction = false;
  bool transaction_failed = false;
  int pending_left = 0;
  protocol::ByteBuffer<16> result;
  int ls_writes = 0;
  int ls_reads = 0;
  int ls_get_status = 0;

  // A HiTechnic compass (version "\xfdV1.23  ") showing the heading.
  static FakeI2cBrick compass(int heading_deg);
  void set_heading(int heading_deg);
  void set_string(std::uint8_t reg, std::string_view eight_chars);

  std::vector<Bytes> handle(std::span<const std::uint8_t> request);
  ScriptedLink::Script script() {
    return [this](std::span<const std::uint8_t> r) { return handle(r); };
  }
};

}  // namespace nxtloop::testing
