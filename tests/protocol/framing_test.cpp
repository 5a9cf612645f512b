// SPDX-License-Identifier: GPL-3.0-or-later
// Bluetooth stream reassembly: short reads, several frames in one read, bad lengths.
#include <gtest/gtest.h>

#include <vector>

#include "protocol/framing.hpp"

namespace nxtloop::protocol {
namespace {

using Bytes = std::vector<std::uint8_t>;

Bytes next_or_empty(FrameReassembler& r) {
  auto f = r.next();
  EXPECT_TRUE(f.ok());
  if (!f || !f->has_value()) return {};
  return Bytes((*f)->begin(), (*f)->end());
}

TEST(Framing, RefusesEmptyAndOverLongTelegrams) {
  std::array<std::uint8_t, kMaxFrameSize> out{};
  EXPECT_EQ(frame_telegram(Bytes{}, out).error().code, Errc::BadFrameLength);
  EXPECT_EQ(frame_telegram(Bytes(65, 0), out).error().code, Errc::BadFrameLength);
  EXPECT_EQ(*frame_telegram(Bytes(64, 0), out), 66u);
}

TEST(FrameReassembler, AssemblesAFrameFedOneByteAtATime) {
  FrameReassembler r;
  const Bytes stream{0x05, 0x00, 0x02, 0x0b, 0x00, 0x28, 0x23};
  for (std::size_t i = 0; i + 1 < stream.size(); ++i) {
    r.feed(std::span{stream}.subspan(i, 1));
    EXPECT_TRUE(next_or_empty(r).empty());
  }
  r.feed(std::span{stream}.last(1));
  EXPECT_EQ(next_or_empty(r), (Bytes{0x02, 0x0b, 0x00, 0x28, 0x23}));
  EXPECT_EQ(r.buffered(), 0u);
}

TEST(FrameReassembler, SplitsSeveralFramesInOneRead) {
  FrameReassembler r;
  const Bytes stream{0x03, 0x00, 0x02, 0x04, 0x00, 0x04, 0x00, 0x02, 0x0e, 0x00, 0x07, 0x03};
  r.feed(stream);
  EXPECT_EQ(next_or_empty(r), (Bytes{0x02, 0x04, 0x00}));
  EXPECT_EQ(next_or_empty(r), (Bytes{0x02, 0x0e, 0x00, 0x07}));
  EXPECT_TRUE(next_or_empty(r).empty());
  EXPECT_EQ(r.buffered(), 1u);  // the start of a third frame stays for the next read
}

TEST(FrameReassembler, ZeroLengthIsAnErrorAndStaysOne) {
  FrameReassembler r;
  r.feed(Bytes{0x00, 0x00, 0x02});
  auto f = r.next();
  ASSERT_FALSE(f.ok());
  EXPECT_EQ(f.error().code, Errc::BadFrameLength);
  EXPECT_EQ(f.error().actual, 0);
  EXPECT_TRUE(r.failed());
  r.feed(Bytes{0x03, 0x00, 0x02, 0x04, 0x00});
  EXPECT_FALSE(r.next().ok());
  r.reset();
  r.feed(Bytes{0x03, 0x00, 0x02, 0x04, 0x00});
  EXPECT_EQ(next_or_empty(r), (Bytes{0x02, 0x04, 0x00}));
}

TEST(FrameReassembler, LengthOverSixtyFourIsAnError) {
  FrameReassembler r;
  r.feed(Bytes{0x41, 0x00});
  auto f = r.next();
  ASSERT_FALSE(f.ok());
  EXPECT_EQ(f.error().actual, 65);
  EXPECT_EQ(f.error().message(),
            "bad frame length 65 (a telegram is 1 to 64 bytes): the stream is out of step or the "
            "peer is not an NXT");
  FrameReassembler big;
  big.feed(Bytes{0x00, 0x01});  // 256
  EXPECT_FALSE(big.next().ok());
}

TEST(FrameReassembler, KeepsTakingBytesAcrossManyFullFrames) {
  FrameReassembler r;
  Bytes frame(66, 0xAB);
  frame[0] = 64, frame[1] = 0;
  for (int i = 0; i < 100; ++i) {
    std::size_t taken = 0;
    while (taken < frame.size()) {
      taken += r.feed(std::span{frame}.subspan(taken));
      auto f = r.next();
      ASSERT_TRUE(f.ok());
      if (f->has_value()) {
        EXPECT_EQ((*f)->size(), 64u);
      }
    }
  }
}

}  // namespace
}  // namespace nxtloop::protocol
