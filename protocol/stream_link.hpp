// SPDX-License-Identifier: GPL-3.0-or-later
// A link over a byte stream with Bluetooth framing: an RFCOMM socket, a serial device
// (/dev/rfcommN, a pseudo-terminal) or a TCP socket. The stream logic lives here once; the
// three kinds differ only in how the descriptor is opened (rfcomm_link, serial_link,
// tcp_link).
#pragma once

#include <array>
#include <string>

#include "protocol/framing.hpp"
#include "protocol/link.hpp"
#include "protocol/unique_fd.hpp"

namespace nxtloop::protocol {

class StreamLink final : public Link {
 public:
  // Takes a connected stream descriptor; it is made non-blocking.
  StreamLink(UniqueFd fd, std::string name);

  Result<void> send(std::span<const std::uint8_t> telegram, Milliseconds timeout) override;
  Result<std::size_t> receive(std::span<std::uint8_t> out, Milliseconds timeout) override;
  const std::string& name() const override { return name_; }
  bool carries_program_frames() const override { return true; }
  bool waits_cooperatively() const override { return true; }
  void hold() override { held_ = true; }
  Result<void> release(Milliseconds timeout) override;
  // System calls made, for the benchmarks: writes (and sends), reads, polls.
  struct Calls {
    std::uint64_t writes = 0, reads = 0, polls = 0;
  };
  const Calls& calls() const noexcept { return calls_; }

  int fd() const noexcept { return fd_.get(); }

 private:
  UniqueFd fd_;
  std::string name_;
  bool is_socket_ = false;
  bool out_of_step_ = false;  // a frame went out half-written: the peer cannot resync
  FrameReassembler in_;
  // Frames gathered while held (hold/release): four telegrams of 64 bytes and their prefixes.
  bool held_ = false;
  std::array<std::uint8_t, 4 * kMaxFrameSize> gathered_{};
  std::size_t gathered_size_ = 0;
  Calls calls_;
  Result<void> write_all(std::span<const std::uint8_t> bytes, Milliseconds timeout);
};

}  // namespace nxtloop::protocol
