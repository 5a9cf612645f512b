// SPDX-License-Identifier: GPL-3.0-or-later
// The one error type of the protocol layer: a small value (no heap), built where the fault
// is seen and turned into words only when a person is to read it.
#pragma once

#include <cstdint>
#include <string>

#include "protocol/status.hpp"

namespace nxtloop::protocol {

enum class Errc : std::uint8_t {
  // Encoding.
  BufferTooSmall,   // the caller's buffer cannot hold the telegram
  InvalidArgument,  // a field is out of the range the protocol allows (detail names it)
  // Decoding.
  Empty,          // no bytes at all
  TooLong,        // over 64 bytes, or more bytes than the telegram's fields take
  Truncated,      // fewer bytes than the telegram's fields take
  WrongType,      // type byte is not what was expected
  WrongOpcode,    // reply to another command
  UnknownOpcode,  // an opcode the protocol table does not have
  WrongLength,    // reply length differs from the table's
  UnknownStatus,  // status byte no firmware sends
  BrickStatus,    // the brick answered with a failure status (see `status`)
  BadField,       // a field's value is impossible (e.g. a count over its buffer)
  // Framing.
  BadFrameLength,  // a Bluetooth length prefix of 0 or over 64
  // Links.
  Timeout,          // nothing (or not all) arrived in time
  Disconnected,     // the peer closed the link
  IoError,          // the operating system refused a read or write (sys_errno)
  NoDevice,         // no brick where the spec points
  AccessDenied,     // permissions (udev rule, group)
  NotSupported,     // the machine lacks the facility (no Bluetooth stack)
  ConnectFailed,    // the peer did not accept a connection (sys_errno)
  PartialTransfer,  // a USB transfer moved fewer bytes than asked
  UsbError,         // a libusb call failed (sys_code holds the libusb code)
  // Client and drivers.
  UnexpectedReply,    // a reply arrived that no request is waiting for
  TooManyPending,     // the pipeline of outstanding requests is full
  NotACompass,        // the I2C device's identification strings are not a HiTechnic compass
  CalibrationFailed,  // the compass reported a failed hard-iron calibration
};

struct Error {
  Errc code = Errc::IoError;
  // The opcode concerned, kNoOpcode when none.
  std::uint16_t opcode = kNoOpcode;
  // The brick's status byte, meaningful for BrickStatus and UnknownStatus.
  std::uint8_t status = 0;
  // Expected and actual sizes for length errors; the bad value for BadFrameLength.
  std::int32_t expected = 0;
  std::int32_t actual = 0;
  // errno for IoError/ConnectFailed/NotSupported, a libusb_error code for UsbError.
  int sys_code = 0;
  // A static string naming the field or call concerned; never owned.
  const char* detail = nullptr;

  static constexpr std::uint16_t kNoOpcode = 0x100;

  Status brick_status() const noexcept { return Status{status}; }
  bool is_status(Status s) const noexcept { return code == Errc::BrickStatus && status == static_cast<std::uint8_t>(s); }

  // One line a person can act on, e.g. "LSREAD: brick answered 0xE0 CHANNEL_NOT_CONFIGURED:
  // channel not configured or busy: set the port to LOWSPEED_9V first".
  std::string message() const;
};

std::string_view errc_name(Errc code) noexcept;

inline Error make_error(Errc code, const char* detail = nullptr) {
  Error e;
  e.code = code;
  e.detail = detail;
  return e;
}

}  // namespace nxtloop::protocol
