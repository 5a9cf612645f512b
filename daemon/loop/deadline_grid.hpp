// SPDX-License-Identifier: GPL-3.0-or-later
// Where the loops of many robots in one process put their deadlines, so that they fall
// together: a loop of period P joins one of kPhases phases of that period (offsets
// 0, P/kPhases, 2P/kPhases, ... from one epoch), and its deadlines are that phase's. The
// robots of a phase then start their cycles on one wake-up of the fiber loop
// (protocol/fiber_loop.hpp), one after another, and their replies come back close enough
// together to be taken on the next.
//
// A phase holds as many robots as run, one after another, in the grid's phase budget
// (kDefaultPhaseBudget, half a millisecond; [server] phase_budget_us) at kRobotCycleCost each, or in a twentieth of the period if that is shorter
// (half of what makes a cycle late, a tenth of the period): the last robot of a phase starts
// that much after its deadline. The first phase with room is taken, in the order 0, 8, 4,
// 12, 2, 10, ... (bit-reversed: the phases taken are spread evenly over the period, so
// that one phase's replies do not fall on the next one's deadlines), and when all are full
// the least loaded. A phase holds 20 robots at 20 Hz and at 100 Hz, 10 at 200 Hz.
//
// The budget trades wake-ups for lateness. One phase of 100 robots at 20 Hz (a twentieth of
// the period) cost the fewest wake-ups, but its last robots started 2 ms late, and a stall
// of the machine of 3 ms made them late (over a tenth of the period): 0.41 % of the cycles
// of 256 robots were late against 0.22 % of a bare timer's beside them. At half a
// millisecond, 0.13 % against 0.17 % (bench/README.md "The deadline grid's phases").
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
  // How long the robots of one phase take to start, one after another, at most (unless the
  // period's twentieth is shorter).
  static constexpr Clock::duration kDefaultPhaseBudget = std::chrono::microseconds{500};

  explicit DeadlineGrid(Clock::time_point epoch, Clock::duration phase_budget = kDefaultPhaseBudget)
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
