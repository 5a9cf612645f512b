// SPDX-License-Identifier: GPL-3.0-or-later
// The emulated brick: telegrams served a second in-process, and the cost of keeping
// emulated robots in real time at 100 control cycles a second.
#include <benchmark/benchmark.h>

#include <array>
#include <vector>

#include "protocol/codec.hpp"
#include "sim/brick_server.hpp"

namespace nxtloop::sim {
namespace {

using namespace protocol;

struct CycleTelegrams {
  std::array<std::array<std::uint8_t, kMaxTelegramSize>, 6> bytes{};
  std::array<std::size_t, 6> sizes{};
  CycleTelegrams() {
    const auto i2c = ByteBuffer<16>::from(std::array<std::uint8_t, 2>{0x02, 0x42});
    sizes[0] = *encode_command(SetOutputState{kPortA, 40, output_mode::kMotorOn, RegulationMode::Idle, 0, RunState::Running, 0},
                               ReplyRequest::NotWanted, bytes[0]);
    sizes[1] = *encode_command(SetOutputState{kPortB, -40, output_mode::kMotorOn, RegulationMode::Idle, 0, RunState::Running, 0},
                               ReplyRequest::NotWanted, bytes[1]);
    sizes[2] = *encode_command(LsWrite{0, i2c, 2}, ReplyRequest::NotWanted, bytes[2]);
    sizes[3] = *encode_command(GetOutputState{kPortA}, ReplyRequest::Wanted, bytes[3]);
    sizes[4] = *encode_command(GetOutputState{kPortB}, ReplyRequest::Wanted, bytes[4]);
    sizes[5] = *encode_command(LsRead{0}, ReplyRequest::Wanted, bytes[5]);
  }
  std::span<const std::uint8_t> operator[](std::size_t i) const { return {bytes[i].data(), sizes[i]}; }
};

// A brick whose compass port is set up, at time zero.
struct Robot {
  explicit Robot(std::uint64_t seed) : brick(RobotConfig{}, seed), server(brick, LinkLatency::none(), {}, seed) {
    std::array<std::uint8_t, kMaxTelegramSize> buf{};
    const auto n = *encode_command(SetInputMode{0, SensorType::LowSpeed9V, sensor_mode::kRaw}, ReplyRequest::NotWanted, buf);
    server.handle(std::span{buf}.first(n), {});
  }
  EmulatedBrick brick;
  BrickServer server;
};

void BM_ServeTelegramsInProcess(benchmark::State& state) {
  Robot robot{1};
  const CycleTelegrams cycle;
  Clock::time_point t{};
  std::size_t i = 0;
  for (auto _ : state) {
    t += std::chrono::microseconds{100};  // 10 000 telegrams a simulated second
    auto out = robot.server.handle(cycle[i], t);
    benchmark::DoNotOptimize(out);
    i = (i + 1) % 6;
  }
  state.SetItemsProcessed(state.iterations());
  state.SetLabel("items = telegrams served (physics included)");
}
BENCHMARK(BM_ServeTelegramsInProcess);

// One simulated second of N robots, each at 100 path-tracking cycles (six telegrams, three
// replies) and 1 kHz physics. CPU time per iteration over one second is the share of a
// core that keeping them in real time takes.
void BM_RobotsInRealTimeAt100Hz(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  std::vector<std::unique_ptr<Robot>> robots;
  for (std::size_t r = 0; r < n; ++r) robots.push_back(std::make_unique<Robot>(r + 1));
  const CycleTelegrams cycle;
  Clock::time_point t{};
  for (auto _ : state) {
    for (int c = 0; c < 100; ++c) {
      t += std::chrono::milliseconds{10};
      for (auto& robot : robots) {
        for (std::size_t i = 0; i < 6; ++i) benchmark::DoNotOptimize(robot->server.handle(cycle[i], t));
      }
    }
  }
  state.counters["robots"] = static_cast<double>(n);
  state.SetLabel("one iteration = one simulated second, so time / 1 s = share of a core");
}
BENCHMARK(BM_RobotsInRealTimeAt100Hz)->Arg(1)->Arg(64)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace nxtloop::sim
