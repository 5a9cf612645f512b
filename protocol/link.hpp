// SPDX-License-Identifier: GPL-3.0-or-later
// A link carries whole telegrams to and from one brick. Each implementation adds its own
// framing (none on USB, a length prefix on Bluetooth streams) and honours a timeout on every
// call; none of them ever blocks past it.
#pragma once

#include <chrono>
#include <cstdint>
#include <span>
#include <string>

#include "protocol/result.hpp"

namespace nxtloop::protocol {

using Milliseconds = std::chrono::milliseconds;

// How many telegrams a client keeps in flight on a link that sets no limit of its own.
inline constexpr std::size_t kDefaultMaxPending = 16;

class Link {
 public:
  virtual ~Link() = default;

  // Sends one telegram of 1 to 64 bytes.
  virtual Result<void> send(std::span<const std::uint8_t> telegram, Milliseconds timeout) = 0;

  // Receives one telegram into out (64 bytes suffice) and returns its size.
  virtual Result<std::size_t> receive(std::span<std::uint8_t> out, Milliseconds timeout) = 0;

  // The brick spec this link reaches, e.g. "usb:0016530A0B0C" or "tty:/dev/rfcomm0".
  virtual const std::string& name() const = 0;

  // How many telegrams may be on their way to the brick, counted from the oldest one whose
  // reply has not been read yet, before the link itself stalls (see UsbLink).
  virtual std::size_t max_pending() const { return kDefaultMaxPending; }

  // Whether a program on the brick can send telegrams on this link unasked (a Bluetooth
  // stream: BluetoothWrite on the master connection). False on USB, where the brick only
  // answers.
  virtual bool carries_program_frames() const { return false; }

  // Whether every wait of this link goes through the clock it was given or poll_one
  // (protocol/fiber_loop.hpp), so that it can run on a fiber of a FiberLoop: the stream links
  // (tty, rfcomm, tcp) and the emulated brick's link do; USB (libusb's synchronous
  // transfers block the thread) does not.
  virtual bool waits_cooperatively() const { return false; }

  // Telegrams sent between hold() and release() may leave in one system call: a stream link
  // gathers their frames and release() writes them together. A link that carries one
  // telegram a transfer (USB) sends each at once and ignores both.
  virtual void hold() {}
  virtual Result<void> release(Milliseconds /*timeout*/) { return {}; }
};

}  // namespace nxtloop::protocol
