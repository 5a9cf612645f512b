// SPDX-License-Identifier: GPL-3.0-or-later
// The fixed-rate loop (ros2_control's read/update/write at a period): each cycle starts at
// an absolute deadline, start + k * period (clock_nanosleep with TIMER_ABSTIME on the real
// clock; exactly one period a cycle on the simulated clock). The overrun policy: a cycle
// that starts more than a period after its deadline skips the deadlines it missed (it takes
// the latest one not after its start as its own, and the next is a period after that), so
// lateness never piles up: it stays under a period, and the skipped deadlines are counted.
// When the brick helper pushes samples (Experiment::paced_by_brick) the brick's own period
// paces the loop instead: no sleep, each cycle waits for the next sample frame.
// Every way out stops the motors.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "daemon/loop/deadline_grid.hpp"
#include "daemon/loop/experiment.hpp"
#include "daemon/loop/telemetry.hpp"
#include "protocol/clock.hpp"

namespace nxtloop::daemon {

// What the whole process cost the host over the run's steady cycles (the first
// kHostCostWarmup cycles and everything before them are left out: start-up, the link
// probe, the first reads that fault pages in): CPU of every thread, user + system
// (CLOCK_PROCESS_CPUTIME_ID), and context switches of every thread (getrusage RUSAGE_SELF),
// as `top` and `time` see them. In a process that runs several experiments at once (the
// classroom service) the figures are the process's, not one experiment's.
struct HostCost {
  static constexpr std::uint64_t kHostCostWarmup = 10;
  std::uint64_t cycles = 0;  // cycles measured; 0: the run was too short to measure
  double cpu_s = 0;
  long voluntary_switches = 0, involuntary_switches = 0;
  double cpu_us_per_cycle() const { return cycles ? 1e6 * cpu_s / static_cast<double>(cycles) : 0.0; }
};

struct RunReport {
  bool ok = false;
  std::string failure;   // what went wrong, one line, when !ok
  int signal = 0;        // the signal that stopped the run, if one did
  std::uint64_t cycles = 0;
  std::uint64_t late_cycles = 0;  // started more than a tenth of a period after the deadline
  std::uint64_t skipped_deadlines = 0;  // by the overrun policy
  std::uint64_t stale_samples = 0;      // cycles that reused the previous compass reading
  std::uint64_t controller_not_a_number = 0;  // a file's answers that were not a number (used as 0)
  std::uint64_t refused_outputs = 0;  // commands that were not a motor power: the run ended on the first
  std::uint64_t timeouts = 0;  // replies lost or garbled (is_lost_reply), each costing its cycle
  double rate_hz = 0.0;       // the rate in use (chosen by the probe with rate_auto)
  LinkProbe probe;            // what set-up measured of the link
  std::string rate_warning;   // the rate asked for is more than the link sustains
  std::vector<double> lateness_ms;  // per cycle
  std::string mode_note;            // the mode in use and why (Experiment::mode_note)
  bool helper = false;              // the brick helper ran the brick's side
  std::uint64_t helper_samples_lost = 0, helper_samples_skipped = 0, watchdog_samples = 0;
  bool motors_stopped = false;      // the stop was confirmed by the brick
  std::string stop_failure;         // why it could not be, if not
  HostCost host;                    // the steady cycles' cost to the host
};

// A late cycle: one that started over a tenth of a period after its deadline.
constexpr bool is_late_cycle(double late_ms, double period_s) noexcept { return late_ms > 100.0 * period_s; }

// A reply that did not come in time, or came and does not decode as the reply it answers (a
// byte garbled on the way: the NXT protocol carries no checksum, so a flipped bit shows only
// as a wrong type, opcode, status, length or field). Up to max_consecutive_timeouts of them
// in a row cost their cycles (the motors keep the last command); one more ends the run.
constexpr bool is_lost_reply(protocol::Errc e) noexcept {
  using protocol::Errc;
  switch (e) {
    case Errc::Timeout:
    case Errc::TooLong:
    case Errc::Truncated:
    case Errc::WrongType:
    case Errc::WrongOpcode:
    case Errc::WrongLength:
    case Errc::UnknownStatus:
    case Errc::BadField:
    case Errc::BadFrameLength:
      return true;
    default:
      return false;
  }
}

// Sets the experiment up, runs it until it finishes, reaches its limits, fails, or
// `stop_signal` becomes non-zero; then stops the motors.
// `on_ready`, if given, is called once the set-up has succeeded, before the first cycle
// (to print the rate chosen and any warning).
// `grid`, if given, places the deadlines where other loops of the same period fall
// (deadline_grid.hpp: the classroom service); otherwise the first deadline is the start.
RunReport run_experiment(Experiment& experiment, protocol::Clock& clock, TelemetryWriter& telemetry,
                         const std::atomic<int>& stop_signal,
                         const std::function<void(const Experiment&)>& on_ready = {}, DeadlineGrid* grid = nullptr);

}  // namespace nxtloop::daemon
