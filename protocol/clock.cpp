// SPDX-License-Identifier: GPL-3.0-or-later
#include "protocol/clock.hpp"

#include <time.h>

#include <cerrno>

#include "protocol/fiber_loop.hpp"

namespace nxtloop::protocol {

// libstdc++'s steady_clock reads CLOCK_MONOTONIC, so its epoch is the one clock_nanosleep
// takes.
Clock::time_point SteadyClock::now() { return std::chrono::steady_clock::now(); }

void SteadyClock::sleep_until(time_point t) {
  // On a fiber of a FiberLoop the loop keeps the time: the fiber yields until t.
  if (fiber_sleep_until(t)) return;
  const auto ns = t.time_since_epoch().count();
  timespec ts{static_cast<time_t>(ns / 1'000'000'000), static_cast<long>(ns % 1'000'000'000)};
  while (::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

}  // namespace nxtloop::protocol
