// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/run_loop.hpp"

#include <fmt/format.h>

#include <chrono>
#include <exception>

namespace nxtloop::daemon {

using protocol::Clock;
using protocol::Errc;

RunReport run_experiment(Experiment& experiment, Clock& clock, TelemetryWriter& telemetry,
                         const std::atomic<int>& stop_signal) {
  RunReport report;
  const auto& cfg = experiment.config();
  const auto period = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(cfg.period_s()));
  const std::uint64_t limit_by_time =
      cfg.max_duration_s > 0 ? static_cast<std::uint64_t>(std::ceil(cfg.max_duration_s * cfg.rate_hz)) : 0;
  std::uint64_t limit = cfg.max_cycles;
  if (limit_by_time > 0 && (limit == 0 || limit_by_time < limit)) limit = limit_by_time;
  if (cfg.record_lateness) report.lateness_ms.reserve(limit > 0 ? limit : 1 << 16);
  try {
    if (auto s = experiment.set_up(); !s) {
      report.failure = fmt::format("set-up failed: {}", s.error().message());
    } else {
      const auto start = clock.now();
      int consecutive_timeouts = 0;
      for (std::uint64_t k = 0; limit == 0 || k < limit; ++k) {
        if (const int sig = stop_signal.load(); sig != 0) {
          report.signal = sig;
          break;
        }
        const auto deadline = start + period * static_cast<std::int64_t>(k);
        clock.sleep_until(deadline);
        const auto woke = clock.now();
        const double late_ms = std::chrono::duration<double, std::milli>(woke - deadline).count();
        TelemetryRow row;
        row.cycle = k;
        row.t_s = std::chrono::duration<double>(deadline - start).count();
        row.late_ms = late_ms;
        auto r = experiment.cycle(k, row);
        row.busy_ms = std::chrono::duration<double, std::milli>(clock.now() - woke).count();
        ++report.cycles;
        if (cfg.record_lateness) report.lateness_ms.push_back(late_ms);
        if (late_ms > 100.0 * cfg.period_s()) ++report.late_cycles;  // ms vs 10 % of the period
        telemetry.push(row);
        if (!r) {
          if (r.error().code == Errc::Timeout && ++consecutive_timeouts < cfg.max_consecutive_timeouts) {
            ++report.timeouts;
            continue;  // one lost reply: keep the last command, try the next cycle
          }
          report.failure = consecutive_timeouts >= cfg.max_consecutive_timeouts
                               ? fmt::format("{} timeouts in a row: {}", consecutive_timeouts, r.error().message())
                               : r.error().message();
          break;
        }
        consecutive_timeouts = 0;
        if (experiment.finished()) break;
      }
      report.ok = report.failure.empty() && report.signal == 0;
    }
  } catch (const std::exception& e) {
    report.ok = false;
    report.failure = fmt::format("internal error: {}", e.what());
  } catch (...) {
    report.ok = false;
    report.failure = "internal error";
  }
  // The failsafe, whatever happened above.
  try {
    auto stopped = experiment.stop_motors();
    report.motors_stopped = stopped.ok();
    if (!stopped) report.stop_failure = stopped.error().message();
  } catch (...) {
    report.stop_failure = "internal error while stopping the motors";
  }
  return report;
}

}  // namespace nxtloop::daemon
