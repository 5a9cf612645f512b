// SPDX-License-Identifier: GPL-3.0-or-later
// Time, injected (architecture.md): whatever waits takes a Clock, so that a simulated clock
// can make a whole run deterministic and faster than real time.
#pragma once

#include <chrono>

namespace nxtloop::protocol {

class Clock {
 public:
  using duration = std::chrono::nanoseconds;
  using time_point = std::chrono::time_point<std::chrono::steady_clock, duration>;

  virtual ~Clock() = default;
  virtual time_point now() = 0;
  // Returns at or after t (never before).
  virtual void sleep_until(time_point t) = 0;
  void sleep_for(duration d) { sleep_until(now() + d); }
};

// CLOCK_MONOTONIC, with absolute-deadline sleeps (clock_nanosleep, TIMER_ABSTIME).
class SteadyClock final : public Clock {
 public:
  time_point now() override;
  void sleep_until(time_point t) override;
};

}  // namespace nxtloop::protocol
