// SPDX-License-Identifier: GPL-3.0-or-later
// A control cycle allocates nothing: this binary counts every operator new made on the
// cycle's thread (the telemetry writer's thread may allocate; it is not the cycle).
#include <gtest/gtest.h>

#include "daemon/experiment.hpp"
#include "sim/memory_link.hpp"
#include "sim/sim_clock.hpp"
#include "tests/support/counting_new.hpp"

namespace nxtloop::daemon {
namespace {

long allocations_in_cycles(ExperimentConfig cfg, int cycles) {
  sim::SimClock clock;
  sim::InProcessBrick emu{{}, clock};
  protocol::BrickClient client{emu.link()};
  Experiment e{client, clock, cfg};
  EXPECT_TRUE(e.set_up().ok());
  TelemetryRow row;
  const auto period = std::chrono::milliseconds{10};
  return testing::allocations_in([&] {
    for (int k = 0; k < cycles; ++k) {
      clock.sleep_until(clock.now() + period);
      if (!e.cycle(static_cast<std::uint64_t>(k), row)) break;
    }
  });
}

TEST(CycleAllocations, CountingWorks) {
  void* p = nullptr;
  EXPECT_EQ(testing::allocations_in([&] { p = ::operator new(8); }), 1);
  ::operator delete(p);
}

TEST(CycleAllocations, AnOrientationCycleAllocatesNothing) {
  ExperimentConfig cfg;
  EXPECT_EQ(allocations_in_cycles(cfg, 2000), 0);
}

TEST(CycleAllocations, APathCycleAllocatesNothing) {
  ExperimentConfig cfg;
  cfg.kind = ExperimentKind::Path;
  cfg.waypoints = {{1, 0}, {1, 1}};
  EXPECT_EQ(allocations_in_cycles(cfg, 2000), 0);
  cfg.heading_source = HeadingSource::Fused;
  EXPECT_EQ(allocations_in_cycles(cfg, 2000), 0);
}

}  // namespace
}  // namespace nxtloop::daemon
