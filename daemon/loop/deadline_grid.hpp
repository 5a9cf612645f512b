// SPDX-License-Identifier: GPL-3.0-or-later
// Where the loops of many robots in one process put their deadlines, so that they fall
// together: a loop of period P joins one of kPhases phases of that period (offsets
// 0, P/kPhases, 2P/kPhases, ... from one epoch), and its deadlines are that phase's. The
// robots of a phase then start their cycles on one wake-up of the fiber loop
// (protocol/fiber_loop.hpp), one after another, and their replies come back close enough
// together to be taken on the next.
//
// A phase holds as many robots as start, one after another, within its budget at
// kRobotCycleCost each: by default a thirtieth of the period (a third of what makes a
// cycle late, a tenth of the period: 1.67 ms and 66 robots at 20 Hz, 0.33 ms and 13 at
// 100 Hz), or a budget of the service's ([server] phase_budget_us), at most a tenth of the
// period. The first phase with room is taken, in the order 0, 8, 4, 12, 2, 10, ...
// (bit-reversed: the phases taken are spread evenly over the period, so that one phase's
// replies do not fall on the next one's deadlines), and when all are full the least loaded.
//
// The budget trades wake-ups for lateness: each phase costs the loop a wake-up for its
// deadline and one or more for its replies, and the last robot of a phase starts a budget
// after its deadline, so that a smaller stall of the machine makes it late. Measured
// (bench/README.md "The deadline grid's phases"): phases of 100 robots at 20 Hz (a
// twentieth of the period) made 0.18 % of 256 robots' cycles late against 0.12 % of a
// bare timer's beside them; phases of 20, 0.03 % against 0.07 %, but 64 robots then took
// 3.5 % of a core against 2.8 % in one phase.
#pragma once

#include <array>
#include <chrono>
#include <cstdint>
#include <map>
#include <mutex>

#include "protocol/clock.hpp"

namespace nxtloop::daemon {

class DeadlineGrid {
 public:
  using Clock = protocol::Clock;
  static constexpr std::uint32_t kPhases = 16;
  // What one robot's cycle costs the loop's thread, whole (bench/README.md "nxtloopd": 20 to
  // 45 us a robot cycle measured on a 2-core VM): sizes the phases.
  static constexpr Clock::duration kRobotCycleCost = std::chrono::microseconds{25};

  // phase_budget: how long the robots of one phase take to start, one after another, at
  // most (capped at a tenth of the period); zero: a thirtieth of each period.
  explicit DeadlineGrid(Clock::time_point epoch, Clock::duration phase_budget = Clock::duration::zero())
      : epoch_(epoch), phase_budget_(phase_budget) {}

  struct Place {
    Clock::duration period{};
    std::uint32_t phase = 0;
    bool joined = false;
  };
  // The first deadline at or after `now` of the phase taken for a loop of `period`; `place`
  // is what leave() gives back.
  Clock::time_point join(Clock::time_point now, Clock::duration period, Place& place);
  void leave(Place& place);
  // How many robots one phase of this period holds before the next phase is taken.
  std::uint32_t capacity(Clock::duration period) const noexcept;
  // Robots in each phase of this period now.
  std::array<std::uint32_t, kPhases> occupancy(Clock::duration period) const;

 private:
  Clock::time_point epoch_;
  Clock::duration phase_budget_;
  mutable std::mutex mutex_;
  std::map<Clock::duration::rep, std::array<std::uint32_t, kPhases>> phases_;
};

// Joins on construction, leaves on destruction (a run's whole life).
class GridPlace {
 public:
  GridPlace(DeadlineGrid* grid, protocol::Clock::time_point now, protocol::Clock::duration period)
      : grid_(grid), start_(grid ? grid->join(now, period, place_) : now) {}
  ~GridPlace() {
    if (grid_) grid_->leave(place_);
  }
  GridPlace(const GridPlace&) = delete;
  GridPlace& operator=(const GridPlace&) = delete;
  protocol::Clock::time_point start() const noexcept { return start_; }

 private:
  DeadlineGrid* grid_;
  DeadlineGrid::Place place_;
  protocol::Clock::time_point start_;
};

}  // namespace nxtloop::daemon
