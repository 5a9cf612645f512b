// SPDX-License-Identifier: GPL-3.0-or-later
// A clock for tests: time moves only when something sleeps.
#pragma once

#include "protocol/clock.hpp"

namespace nxtloop::testing {

class ManualClock final : public protocol::Clock {
 public:
  time_point now() override { return now_; }
  void sleep_until(time_point t) override {
    if (t > now_) now_ = t;
    ++sleeps;
  }
  void advance(duration d) { now_ += d; }
  int sleeps = 0;

 private:
  time_point now_{};
};

}  // namespace nxtloop::testing
