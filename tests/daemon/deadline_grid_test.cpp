// SPDX-License-Identifier: GPL-3.0-or-later
// The deadline grid (daemon/loop/deadline_grid.hpp): loops of one period share a phase
// until it is full, their first deadline is the phase's first at or after now, and a loop
// that leaves makes room. Pure arithmetic on given times.
#include <gtest/gtest.h>

#include <chrono>

#include "daemon/loop/deadline_grid.hpp"

namespace nxtloop::daemon {
namespace {

using namespace std::chrono_literals;
using Clock = protocol::Clock;

const Clock::time_point kEpoch{std::chrono::seconds{1000}};

TEST(DeadlineGrid, APhaseHoldsAThirtiethOfThePeriodOfRobotCyclesOrItsOwnBudget) {
  const DeadlineGrid grid{kEpoch};
  EXPECT_EQ(grid.capacity(50ms), 66u);  // 20 Hz: 1.67 ms / 25 us
  EXPECT_EQ(grid.capacity(10ms), 13u);  // 100 Hz: 333 us
  EXPECT_EQ(grid.capacity(5ms), 6u);    // 200 Hz
  EXPECT_EQ(grid.capacity(100us), 1u);  // never none
  // A budget of its own ([server] phase_budget_us), at most a tenth of the period.
  const DeadlineGrid fixed{kEpoch, 500us};
  EXPECT_EQ(fixed.capacity(50ms), 20u);
  EXPECT_EQ(fixed.capacity(2ms), 8u);  // 500 Hz: 200 us
}

TEST(DeadlineGrid, LoopsOfOnePeriodShareDeadlinesUntilThePhaseIsFull) {
  DeadlineGrid grid{kEpoch};
  const auto period = Clock::duration{10ms};
  const auto room = grid.capacity(period);
  std::vector<DeadlineGrid::Place> places(room + 1);
  // Joined at different times, the first `room` loops get deadlines on the epoch's grid.
  for (std::uint32_t i = 0; i < room; ++i) {
    const auto now = kEpoch + 3s + std::chrono::microseconds{137 * i};
    const auto first = grid.join(now, period, places[i]);
    EXPECT_GE(first, now);
    EXPECT_LT(first - now, period);
    EXPECT_EQ((first - kEpoch) % period, Clock::duration::zero()) << i;
    EXPECT_EQ(places[i].phase, 0u);
  }
  // The next one takes the phase half a period later, the next after it a quarter.
  const auto now = kEpoch + 5s + 3ms;
  const auto first = grid.join(now, period, places[room]);
  EXPECT_EQ(places[room].phase, DeadlineGrid::kPhases / 2);
  EXPECT_EQ((first - kEpoch) % period, period / 2);
  EXPECT_GE(first, now);
  EXPECT_EQ(grid.occupancy(period)[0], room);
  EXPECT_EQ(grid.occupancy(period)[DeadlineGrid::kPhases / 2], 1u);
  for (std::uint32_t i = 1; i < room; ++i) {
    DeadlineGrid::Place p;
    grid.join(now, period, p);
  }
  DeadlineGrid::Place quarter;
  EXPECT_EQ((grid.join(now, period, quarter) - kEpoch) % period, period / 4);
  EXPECT_EQ(quarter.phase, DeadlineGrid::kPhases / 4);
  // One leaves phase 0: the next loop goes there again.
  grid.leave(places[3]);
  grid.leave(places[3]);  // twice is once
  DeadlineGrid::Place again;
  grid.join(now, period, again);
  EXPECT_EQ(again.phase, 0u);
  EXPECT_EQ(grid.occupancy(period)[0], room);
}

TEST(DeadlineGrid, OtherPeriodsHaveTheirOwnPhasesAndBeforeTheEpochWorksToo) {
  DeadlineGrid grid{kEpoch};
  DeadlineGrid::Place a, b;
  const auto early = kEpoch - 123ms;
  const auto first = grid.join(early, 50ms, a);
  EXPECT_GE(first, early);
  EXPECT_LT(first - early, Clock::duration{50ms});
  EXPECT_EQ((kEpoch - first) % Clock::duration{50ms}, Clock::duration::zero());
  grid.join(kEpoch + 1s, 10ms, b);
  EXPECT_EQ(a.phase, 0u);
  EXPECT_EQ(b.phase, 0u);
  EXPECT_EQ(grid.occupancy(50ms)[0], 1u);
  EXPECT_EQ(grid.occupancy(10ms)[0], 1u);
  EXPECT_EQ(grid.occupancy(20ms)[0], 0u);
}

TEST(DeadlineGrid, AFullGridFillsTheLeastLoadedPhase) {
  DeadlineGrid grid{kEpoch};
  const auto period = Clock::duration{200us};  // one robot a phase
  ASSERT_EQ(grid.capacity(period), 1u);
  std::vector<DeadlineGrid::Place> p(DeadlineGrid::kPhases + 2);
  for (auto& place : p) grid.join(kEpoch, period, place);
  // Each phase once, in spread order; then the two over go to the least loaded, first
  // in that order: 0 and 8.
  const auto occ = grid.occupancy(period);
  EXPECT_EQ(occ[0], 2u);
  EXPECT_EQ(occ[8], 2u);
  for (std::uint32_t i = 1; i < DeadlineGrid::kPhases; ++i) {
    if (i != 8) {
      EXPECT_EQ(occ[i], 1u) << i;
    }
  }
}

}  // namespace
}  // namespace nxtloop::daemon
