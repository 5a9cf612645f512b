// SPDX-License-Identifier: GPL-3.0-or-later
// A control cycle allocates nothing: this binary counts every operator new made on the
// cycle's thread (the telemetry writer's thread may allocate; it is not the cycle).
#include <gtest/gtest.h>

#include <cstdlib>
#include <new>

#include "daemon/experiment.hpp"
#include "sim/memory_link.hpp"
#include "sim/sim_clock.hpp"

namespace {
thread_local bool t_counting = false;
thread_local long t_allocations = 0;
}  // namespace

void* operator new(std::size_t size) {
  if (t_counting) ++t_allocations;
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc{};
}
void* operator new[](std::size_t size) { return operator new(size); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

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
  t_allocations = 0;
  t_counting = true;
  for (int k = 0; k < cycles; ++k) {
    clock.sleep_until(clock.now() + period);
    const auto r = e.cycle(static_cast<std::uint64_t>(k), row);
    if (!r) break;
  }
  t_counting = false;
  return t_allocations;
}

TEST(CycleAllocations, CountingWorks) {
  t_allocations = 0;
  t_counting = true;
  void* p = ::operator new(8);
  t_counting = false;
  ::operator delete(p);
  EXPECT_EQ(t_allocations, 1);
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
