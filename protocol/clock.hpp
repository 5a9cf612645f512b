// SPDX-License-Identifier: GPL-3.0-or-later
// Time, injected (architecture.md): whatever waits takes a Clock, so that a simulated clock
// can make a whole run deterministic and faster than real time.
#pragma once

#include <array>
#include <chrono>
#include <cstddef>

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

// How late a wake-up or a cycle was, in the buckets every lateness histogram of the project
// uses (a robot's cycles and the fiber loop's timer wake-ups on nxtloopd's /metrics,
// bench/syscall_floor's bare timer): upper bounds in ms, then one over the last.
inline constexpr std::array<double, 8> kLatenessBucketsMs{0.5, 1, 2, 5, 10, 20, 50, 100};
constexpr std::size_t lateness_bucket(double late_ms) noexcept {
  std::size_t b = 0;
  while (b < kLatenessBucketsMs.size() && late_ms > kLatenessBucketsMs[b]) ++b;
  return b;
}

}  // namespace nxtloop::protocol
