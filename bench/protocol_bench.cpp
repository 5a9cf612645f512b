// SPDX-License-Identifier: GPL-3.0-or-later
// Encoding and decoding the telegrams of one path-tracking cycle: two SETOUTPUTSTATE and an
// LSWRITE without reply, two GETOUTPUTSTATE and an LSREAD with; then their three replies.
#include <benchmark/benchmark.h>

#include <array>

#include "protocol/codec.hpp"

namespace nxtloop::protocol {
namespace {

void BM_EncodePathCycle(benchmark::State& state) {
  std::array<std::uint8_t, kMaxTelegramSize> buf{};
  std::int8_t power = 0;
  const auto i2c = ByteBuffer<16>::from(std::array<std::uint8_t, 2>{0x02, 0x42});
  for (auto _ : state) {
    power = static_cast<std::int8_t>((power + 7) % 100);
    std::size_t n = 0;
    n += *encode_command(SetOutputState{kPortA, power, output_mode::kMotorOn, RegulationMode::Idle, 0,
                                        RunState::Running, 0},
                         ReplyRequest::NotWanted, buf);
    benchmark::DoNotOptimize(buf);
    n += *encode_command(SetOutputState{kPortB, static_cast<std::int8_t>(-power), output_mode::kMotorOn,
                                        RegulationMode::Idle, 0, RunState::Running, 0},
                         ReplyRequest::NotWanted, buf);
    benchmark::DoNotOptimize(buf);
    n += *encode_command(GetOutputState{kPortA}, ReplyRequest::Wanted, buf);
    benchmark::DoNotOptimize(buf);
    n += *encode_command(GetOutputState{kPortB}, ReplyRequest::Wanted, buf);
    benchmark::DoNotOptimize(buf);
    n += *encode_command(LsWrite{0, i2c, 2}, ReplyRequest::NotWanted, buf);
    benchmark::DoNotOptimize(buf);
    n += *encode_command(LsRead{0}, ReplyRequest::Wanted, buf);
    benchmark::DoNotOptimize(buf);
    benchmark::DoNotOptimize(n);
  }
  state.SetItemsProcessed(state.iterations() * 6);
  state.SetLabel("items = telegrams encoded");
}
BENCHMARK(BM_EncodePathCycle);

void BM_DecodePathCycle(benchmark::State& state) {
  std::array<std::uint8_t, kMaxTelegramSize> a{}, b{}, c{};
  const auto na = *encode_reply<GetOutputState>(
      OutputState{0, 50, 1, RegulationMode::Idle, 0, RunState::Running, 0, 720, 720, 720}, Status::Success, a);
  const auto nb = *encode_reply<GetOutputState>(
      OutputState{1, -50, 1, RegulationMode::Idle, 0, RunState::Running, 0, -720, -720, -720}, Status::Success, b);
  const auto nc = *encode_reply<LsRead>(LsData{ByteBuffer<16>::from(std::array<std::uint8_t, 2>{45, 1})},
                                        Status::Success, c);
  for (auto _ : state) {
    benchmark::DoNotOptimize(a);
    benchmark::DoNotOptimize(b);
    benchmark::DoNotOptimize(c);
    auto ra = decode_reply<GetOutputState>(std::span{a}.first(na));
    auto rb = decode_reply<GetOutputState>(std::span{b}.first(nb));
    auto rc = decode_reply<LsRead>(std::span{c}.first(nc));
    benchmark::DoNotOptimize(ra);
    benchmark::DoNotOptimize(rb);
    benchmark::DoNotOptimize(rc);
  }
  state.SetItemsProcessed(state.iterations() * 3);
  state.SetLabel("items = replies decoded");
}
BENCHMARK(BM_DecodePathCycle);

}  // namespace
}  // namespace nxtloop::protocol
