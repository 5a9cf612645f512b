// SPDX-License-Identifier: GPL-3.0-or-later
// A control cycle allocates nothing: this binary counts every operator new made on the
// cycle's thread (the telemetry writer's thread may allocate; it is not the cycle).
#include <gtest/gtest.h>

#include "daemon/loop/experiment.hpp"
#include "protocol/helper_client.hpp"
#include "sim/memory_link.hpp"
#include "sim/sim_clock.hpp"
#include "tests/support/counting_new.hpp"

namespace nxtloop::daemon {
namespace {

long allocations_in_cycles(ExperimentConfig cfg, int cycles, const std::string& latency = "usb") {
  sim::SimClock clock;
  sim::InProcessBrickOptions o;
  o.latency = *sim::parse_link_latency(latency);
  sim::InProcessBrick emu{o, clock};
  protocol::BrickClient client{emu.link()};
  Experiment e{client, clock, cfg};
  EXPECT_TRUE(e.set_up().ok());
  EXPECT_EQ(e.helper_active(), cfg.mode == LinkMode::Helper);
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

// With a controller of each kind: the PID, and fuzzy systems run by fuzzylite (the example
// with nine rules, and the exported fuzzy PD as FIS).
TEST(CycleAllocations, ACycleWithEachKindOfControllerAllocatesNothing) {
  const std::string examples = NXTLOOP_EXAMPLES_DIR "/controllers/";
  for (const std::string& spec : {std::string{"pid"}, examples + "pd9.fll", examples + "fuzzy-pd-orientation.fis"}) {
    SCOPED_TRACE(spec);
    auto choice = choose_controller(spec);
    ASSERT_TRUE(choice.ok()) << choice.error();
    ExperimentConfig cfg;
    cfg.controller = *choice;
    EXPECT_EQ(allocations_in_cycles(cfg, 2000), 0);
    cfg.kind = ExperimentKind::Path;
    cfg.waypoints = {{1, 0}, {1, 1}};
    EXPECT_EQ(allocations_in_cycles(cfg, 2000), 0);
  }
}

// With the brick helper: over the Bluetooth model (frames pushed, commands without reply;
// the brick paces, so the sleeps below only let time pass) and over USB (MESSAGEREAD).
TEST(CycleAllocations, AHelperCycleAllocatesNothing) {
#ifndef NXTLOOP_WITH_HELPER
  GTEST_SKIP() << "built with NXTLOOP_BRICK_HELPER=OFF: no helper file";
#endif
  auto rxe = protocol::load_helper_file();
  ASSERT_TRUE(rxe.ok()) << rxe.error();
  for (const std::string latency : {"bt", "usb"}) {
    ExperimentConfig cfg;
    cfg.mode = LinkMode::Helper;
    cfg.helper_rxe = *rxe;
    EXPECT_EQ(allocations_in_cycles(cfg, 500, latency), 0) << latency;
    cfg.kind = ExperimentKind::Path;
    cfg.waypoints = {{1, 0}, {1, 1}};
    EXPECT_EQ(allocations_in_cycles(cfg, 500, latency), 0) << latency;
  }
}

}  // namespace
}  // namespace nxtloop::daemon
