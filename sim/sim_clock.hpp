// SPDX-License-Identifier: GPL-3.0-or-later
// The simulated clock: time moves only when someone sleeps or advances it, so a run is
// deterministic and as fast as the host can compute it.
#pragma once

#include "protocol/clock.hpp"

namespace nxtloop::sim {

class SimClock final : public protocol::Clock {
 public:
  time_point now() override { return now_; }
  void sleep_until(time_point t) override {
    if (t > now_) now_ = t;
  }
  void advance(duration d) { now_ += d; }

 private:
  time_point now_{};
};

}  // namespace nxtloop::sim
