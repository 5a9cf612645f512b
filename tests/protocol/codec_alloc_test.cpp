// SPDX-License-Identifier: GPL-3.0-or-later
// Encoding and decoding allocate nothing: this binary counts every operator new.
#include <gtest/gtest.h>

#include "protocol/codec.hpp"
#include "protocol/framing.hpp"
#include "tests/support/counting_new.hpp"

namespace nxtloop::protocol {
namespace {

using testing::allocations_in;

TEST(CodecAllocations, CountingWorks) {
  void* p = nullptr;
  EXPECT_EQ(allocations_in([&] { p = ::operator new(16); }), 1);
  ::operator delete(p);
}

TEST(CodecAllocations, APathTrackingCycleEncodesAndDecodesWithoutTheHeap) {
  std::array<std::uint8_t, kMaxTelegramSize> buf{};
  std::array<std::uint8_t, kMaxFrameSize> frame{};
  std::array<std::uint8_t, kMaxTelegramSize> state_reply{};
  std::array<std::uint8_t, kMaxTelegramSize> ls_reply{};
  const auto state_n = *encode_reply<GetOutputState>(
      OutputState{0, 50, 1, RegulationMode::Idle, 0, RunState::Running, 0, 720, 720, 720},
      Status::Success, state_reply);
  const auto ls_n = *encode_reply<LsRead>(
      LsData{ByteBuffer<16>::from(std::array<std::uint8_t, 2>{45, 1})}, Status::Success, ls_reply);
  long total = 0;
  FrameReassembler reassembler;
  const long allocations = allocations_in([&] {
    for (int cycle = 0; cycle < 1000; ++cycle) {
      total += *encode_command(SetOutputState{kPortA, 40, output_mode::kMotorOn,
                                              RegulationMode::Idle, 0, RunState::Running, 0},
                               ReplyRequest::NotWanted, buf);
      total += *encode_command(SetOutputState{kPortB, -40, output_mode::kMotorOn,
                                              RegulationMode::Idle, 0, RunState::Running, 0},
                               ReplyRequest::NotWanted, buf);
      total += *encode_command(GetOutputState{kPortA}, ReplyRequest::Wanted, buf);
      total += *encode_command(GetOutputState{kPortB}, ReplyRequest::Wanted, buf);
      total += *encode_command(
          LsWrite{0, ByteBuffer<16>::from(std::array<std::uint8_t, 2>{0x02, 0x42}), 2},
          ReplyRequest::NotWanted, buf);
      const auto n = *encode_command(LsRead{0}, ReplyRequest::Wanted, buf);
      total += *frame_telegram(std::span{buf}.first(n), frame);
      total += decode_reply<GetOutputState>(std::span{state_reply}.first(state_n))->tacho_count;
      total += decode_reply<LsRead>(std::span{ls_reply}.first(ls_n))->data.size;
      total += decode_reply<LsRead>(std::span{state_reply}.first(state_n)).error().code ==
               Errc::WrongOpcode;
      auto decoded = decode_command(std::span{buf}.first(n));
      total += decoded.ok() ? 1 : 0;
      reassembler.feed(std::span{frame}.first(n + 2));
      total += (*reassembler.next())->size();
    }
  });
  EXPECT_EQ(allocations, 0);
  EXPECT_GT(total, 0);
}

TEST(CodecAllocations, EveryCommandAndReplyWithoutTheHeap) {
  std::array<std::uint8_t, kMaxTelegramSize> buf{};
  const Command commands[] = {StartProgram{FileName::from("a.rxe")},
                              StopProgram{},
                              PlaySoundFile{},
                              PlayTone{440, 10},
                              SetOutputState{},
                              SetInputMode{},
                              GetOutputState{},
                              GetInputValues{},
                              ResetInputScaledValue{},
                              MessageWrite::text(0, "x"),
                              ResetMotorPosition{},
                              GetBatteryLevel{},
                              StopSoundPlayback{},
                              KeepAlive{},
                              LsGetStatus{},
                              LsWrite{0, ByteBuffer<16>::from(std::array<std::uint8_t, 1>{2}), 0},
                              LsRead{},
                              GetCurrentProgramName{},
                              MessageRead{},
                              GetFirmwareVersion{},
                              GetDeviceInfo{}};
  long ok = 0;
  const long allocations = allocations_in([&] {
    for (const auto& c : commands) {
      auto n = encode_any_command(c, ReplyRequest::Wanted, buf);
      ok += n.ok();
      ok += decode_command(std::span{buf}.first(*n)).ok();
    }
    ok += encode_reply<GetDeviceInfo>(DeviceInfo{}, Status::Success, buf).ok();
    ok += decode_reply<GetDeviceInfo>(std::span{buf}.first(33)).ok();
    ok += encode_reply<MessageRead>(Message{}, Status::Success, buf).ok();
    ok += decode_reply<MessageRead>(std::span{buf}.first(64)).ok();
  });
  EXPECT_EQ(allocations, 0);
  EXPECT_EQ(ok, 2 * 21 + 4);
}

}  // namespace
}  // namespace nxtloop::protocol
