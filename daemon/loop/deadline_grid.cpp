// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/loop/deadline_grid.hpp"

#include <algorithm>

namespace nxtloop::daemon {

std::uint32_t DeadlineGrid::capacity(Clock::duration period) noexcept {
  const auto budget = period / 20;
  return static_cast<std::uint32_t>(std::max<Clock::duration::rep>(1, budget / kRobotCycleCost));
}

DeadlineGrid::Clock::time_point DeadlineGrid::join(Clock::time_point now, Clock::duration period, Place& place) {
  if (period <= Clock::duration::zero()) return now;
  std::uint32_t phase = 0;
  {
    std::lock_guard lock{mutex_};
    auto& counts = phases_[period.count()];
    const auto room = capacity(period);
    const auto first_with_room = std::find_if(counts.begin(), counts.end(), [&](std::uint32_t c) { return c < room; });
    const auto chosen = first_with_room != counts.end() ? first_with_room : std::min_element(counts.begin(), counts.end());
    phase = static_cast<std::uint32_t>(chosen - counts.begin());
    ++*chosen;
  }
  place = Place{period, phase, true};
  // The phase's deadlines: epoch + offset + k * period; the first not before now.
  const auto origin = epoch_ + period * phase / kPhases;
  if (now <= origin) return origin - period * ((origin - now) / period);
  const auto k = (now - origin + period - Clock::duration{1}) / period;
  return origin + period * k;
}

void DeadlineGrid::leave(Place& place) {
  if (!place.joined) return;
  std::lock_guard lock{mutex_};
  auto it = phases_.find(place.period.count());
  if (it != phases_.end() && it->second[place.phase] > 0) --it->second[place.phase];
  place.joined = false;
}

std::array<std::uint32_t, DeadlineGrid::kPhases> DeadlineGrid::occupancy(Clock::duration period) const {
  std::lock_guard lock{mutex_};
  auto it = phases_.find(period.count());
  return it == phases_.end() ? std::array<std::uint32_t, kPhases>{} : it->second;
}

}  // namespace nxtloop::daemon
