// SPDX-License-Identifier: GPL-3.0-or-later
#include "protocol/framing.hpp"

#include <algorithm>
#include <cstring>

namespace nxtloop::protocol {
namespace {
Error bad_length(std::uint16_t length) {
  Error e = make_error(Errc::BadFrameLength);
  e.actual = length;
  e.expected = static_cast<std::int32_t>(kMaxTelegramSize);
  return e;
}
}  // namespace

Result<std::size_t> frame_telegram(std::span<const std::uint8_t> telegram,
                                   std::span<std::uint8_t> out) noexcept {
  if (telegram.empty() || telegram.size() > kMaxTelegramSize) {
    return bad_length(static_cast<std::uint16_t>(std::min<std::size_t>(telegram.size(), 0xFFFF)));
  }
  if (out.size() < telegram.size() + kFramePrefixSize) return make_error(Errc::BufferTooSmall);
  out[0] = static_cast<std::uint8_t>(telegram.size() & 0xFF);
  out[1] = static_cast<std::uint8_t>(telegram.size() >> 8);
  std::memcpy(out.data() + kFramePrefixSize, telegram.data(), telegram.size());
  return telegram.size() + kFramePrefixSize;
}

void FrameReassembler::compact() noexcept {
  if (begin_ == 0) return;
  std::memmove(buf_.data(), buf_.data() + begin_, end_ - begin_);
  end_ -= begin_;
  begin_ = 0;
}

std::span<std::uint8_t> FrameReassembler::writable() noexcept {
  compact();
  return {buf_.data() + end_, buf_.size() - end_};
}

void FrameReassembler::commit(std::size_t count) noexcept {
  end_ = std::min(buf_.size(), end_ + count);
}

std::size_t FrameReassembler::feed(std::span<const std::uint8_t> bytes) noexcept {
  auto room = writable();
  const auto n = std::min(room.size(), bytes.size());
  std::memcpy(room.data(), bytes.data(), n);
  commit(n);
  return n;
}

Result<std::optional<std::span<const std::uint8_t>>> FrameReassembler::next() noexcept {
  if (failed_) return bad_length(bad_length_);
  if (buffered() < kFramePrefixSize) return std::optional<std::span<const std::uint8_t>>{};
  const std::uint16_t length =
      static_cast<std::uint16_t>(buf_[begin_] | (static_cast<std::uint16_t>(buf_[begin_ + 1]) << 8));
  if (length == 0 || length > kMaxTelegramSize) {
    failed_ = true;
    bad_length_ = length;
    return bad_length(length);
  }
  if (buffered() < kFramePrefixSize + length) return std::optional<std::span<const std::uint8_t>>{};
  std::span<const std::uint8_t> telegram{buf_.data() + begin_ + kFramePrefixSize, length};
  begin_ += kFramePrefixSize + length;
  return std::optional{telegram};
}

}  // namespace nxtloop::protocol
