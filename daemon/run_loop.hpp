// SPDX-License-Identifier: GPL-3.0-or-later
// The fixed-rate loop (ros2_control's read/update/write at a period): cycle k starts at the
// absolute deadline start + k * period (clock_nanosleep with TIMER_ABSTIME on the real
// clock; exactly one period a cycle on the simulated clock). A cycle that starts late is
// run all the same and counted; none is dropped. Every way out stops the motors.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "daemon/experiment.hpp"
#include "daemon/telemetry.hpp"
#include "protocol/clock.hpp"

namespace nxtloop::daemon {

struct RunReport {
  bool ok = false;
  std::string failure;   // what went wrong, one line, when !ok
  int signal = 0;        // the signal that stopped the run, if one did
  std::uint64_t cycles = 0;
  std::uint64_t late_cycles = 0;  // started more than a tenth of a period after the deadline
  std::uint64_t timeouts = 0;
  std::vector<double> lateness_ms;  // per cycle
  bool motors_stopped = false;      // the stop was confirmed by the brick
  std::string stop_failure;         // why it could not be, if not
};

// Sets the experiment up, runs it until it finishes, reaches its limits, fails, or
// `stop_signal` becomes non-zero; then stops the motors.
RunReport run_experiment(Experiment& experiment, protocol::Clock& clock, TelemetryWriter& telemetry,
                         const std::atomic<int>& stop_signal);

}  // namespace nxtloop::daemon
