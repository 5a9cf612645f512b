// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/loop/deadline_grid.hpp"

#include <algorithm>
#include <array>

namespace nxtloop::daemon {

namespace {

// Phase numbers bit-reversed (0, 8, 4, 12, 2, 10, ...): however many phases are taken, they
// are spread evenly over the period, so that one phase's replies and the next phase's
// deadlines do not fall together.
constexpr std::array<std::uint32_t, DeadlineGrid::kPhases> spread_order() {
  std::array<std::uint32_t, DeadlineGrid::kPhases> order{};
  for (std::uint32_t i = 0; i < DeadlineGrid::kPhases; ++i) {
    std::uint32_t r = 0;
    for (std::uint32_t bit = 1, mirror = DeadlineGrid::kPhases / 2; bit < DeadlineGrid::kPhases; bit <<= 1, mirror >>= 1)
      if (i & bit) r |= mirror;
    order[i] = r;
  }
  return order;
}
constexpr auto kSpreadOrder = spread_order();
static_assert(kSpreadOrder[1] == 8 && kSpreadOrder[2] == 4 && kSpreadOrder[3] == 12 && kSpreadOrder[15] == 15);

}  // namespace

std::uint32_t DeadlineGrid::capacity(Clock::duration period) const noexcept {
  const auto budget = phase_budget_ > Clock::duration::zero() ? std::min<Clock::duration>(period / 10, phase_budget_)
                                                               : period / 30;
  return static_cast<std::uint32_t>(std::max<Clock::duration::rep>(1, budget / kRobotCycleCost));
}

DeadlineGrid::Clock::time_point DeadlineGrid::join(Clock::time_point now, Clock::duration period, Place& place) {
  if (period <= Clock::duration::zero()) return now;
  std::uint32_t phase = 0;
  {
    std::lock_guard lock{mutex_};
    auto& counts = phases_[period.count()];
    const auto room = capacity(period);
    // The first phase with room in spread order, else the least loaded (the first of them
    // in that order).
    const auto with_room = std::find_if(kSpreadOrder.begin(), kSpreadOrder.end(), [&](std::uint32_t p) { return counts[p] < room; });
    phase = with_room != kSpreadOrder.end()
                ? *with_room
                : *std::min_element(kSpreadOrder.begin(), kSpreadOrder.end(),
                                    [&](std::uint32_t a, std::uint32_t b) { return counts[a] < counts[b]; });
    ++counts[phase];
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
