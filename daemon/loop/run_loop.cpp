// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/loop/run_loop.hpp"

#include <fmt/format.h>

#include <sys/resource.h>
#include <time.h>

#include <chrono>
#include <exception>

namespace nxtloop::daemon {

using protocol::Clock;
using protocol::Errc;

namespace {

// The process's CPU and context switches so far (all threads).
HostCost process_cost_now() noexcept {
  HostCost c;
  timespec ts{};
  if (::clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts) == 0) c.cpu_s = static_cast<double>(ts.tv_sec) + 1e-9 * ts.tv_nsec;
  rusage u{};
  if (::getrusage(RUSAGE_SELF, &u) == 0) c.voluntary_switches = u.ru_nvcsw, c.involuntary_switches = u.ru_nivcsw;
  return c;
}

}  // namespace

RunReport run_experiment(Experiment& experiment, Clock& clock, TelemetryWriter& telemetry,
                         const std::atomic<int>& stop_signal, const std::function<void(const Experiment&)>& on_ready,
                         DeadlineGrid* grid) {
  RunReport report;
  try {
    experiment.set_stop_flag(&stop_signal);
    if (auto s = experiment.set_up(); !s) {
      // A stop that came during the set-up ends the run as a stop does, not as a failure.
      if (const int sig = stop_signal.load(); sig != 0) {
        report.signal = sig;
      } else {
        report.failure = fmt::format("set-up failed: {}", s.error().message());
      }
    } else {
      // The rate is known now (the probe may have chosen it).
      const auto& cfg = experiment.config();
      report.rate_hz = cfg.rate_hz;
      report.probe = experiment.probe();
      report.rate_warning = experiment.rate_warning();
      report.mode_note = experiment.mode_note();
      if (on_ready) on_ready(experiment);
      const auto period = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(cfg.period_s()));
      // The limits: cycles run, and the run's time (deadlines, skipped ones included).
      const std::uint64_t slots_by_time =
          cfg.max_duration_s > 0 ? static_cast<std::uint64_t>(std::ceil(cfg.max_duration_s * cfg.rate_hz)) : 0;
      if (cfg.record_lateness) {
        const auto n = cfg.max_cycles > 0 ? cfg.max_cycles : slots_by_time;
        report.lateness_ms.reserve(n > 0 ? n : 1 << 16);
      }
      // In a process of many robots, the deadlines go where others' fall (deadline_grid.hpp).
      // (Paced by the brick, the loop has no deadlines of its own to place.)
      const GridPlace place{experiment.paced_by_brick() ? nullptr : grid, clock.now(), period};
      const auto start = place.start();
      experiment.set_time_origin(start);
      int consecutive_timeouts = 0;
      std::uint64_t slot = 0;  // the deadline's index: start + slot * period
      HostCost host_from;      // at the start of cycle kHostCostWarmup
      for (std::uint64_t k = 0; cfg.max_cycles == 0 || k < cfg.max_cycles; ++k) {
        if (slots_by_time > 0 && slot >= slots_by_time) break;
        if (k == HostCost::kHostCostWarmup) host_from = process_cost_now();
        if (const int sig = stop_signal.load(); sig != 0) {
          report.signal = sig;
          break;
        }
        auto deadline = start + period * static_cast<std::int64_t>(slot);
        // With the helper pushing samples the brick keeps the time: the cycle starts now
        // and waits for the next sample itself (experiment.hpp).
        const bool paced = experiment.paced_by_brick();
        if (!paced) clock.sleep_until(deadline);
        const auto woke = clock.now();
        if (paced) deadline = woke;
        // The overrun policy: more than a period late, this cycle takes the latest deadline
        // not after now as its own.
        std::uint32_t skipped = 0;
        if (woke - deadline >= period) {
          const auto behind = static_cast<std::uint64_t>((woke - deadline) / period);
          skipped = static_cast<std::uint32_t>(behind);
          slot += behind;
          deadline += period * static_cast<std::int64_t>(behind);
          report.skipped_deadlines += behind;
        }
        const double late_ms = std::chrono::duration<double, std::milli>(woke - deadline).count();
        TelemetryRow row;
        row.cycle = k;
        row.deadline_s = std::chrono::duration<double>(deadline - start).count();
        row.t_s = std::chrono::duration<double>(woke - start).count();  // the cycle sets when its reading came
        row.late_ms = late_ms;
        row.skipped = skipped;
        auto r = experiment.cycle(k, row);
        // A reply lost or garbled (the NXT protocol has no checksum: a flipped byte shows
        // only as a telegram that does not decode) costs this cycle, not the run.
        const bool lost = !r && is_lost_reply(r.error().code);
        row.lost_reply = lost ? 1 : 0;
        // Paced by the brick, the cycle's wait for its sample is not work: busy is from the
        // sample's arrival (t_s) to the command sent.
        row.busy_ms = paced ? std::max(0.0, std::chrono::duration<double, std::milli>(clock.now() - start).count() -
                                                1000.0 * row.t_s)
                            : std::chrono::duration<double, std::milli>(clock.now() - woke).count();
        ++report.cycles;
        ++slot;
        if (cfg.record_lateness) report.lateness_ms.push_back(late_ms);
        if (is_late_cycle(late_ms, cfg.period_s())) ++report.late_cycles;
        // The wall clock's time of the row (clock_gettime in the vDSO: no system call), for
        // the delay to a dashboard on another machine; not in the CSV.
        row.unix_s = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
        telemetry.push(row);
        if (!r) {
          if (lost && ++consecutive_timeouts < cfg.max_consecutive_timeouts) {
            ++report.timeouts;
            continue;  // one lost reply: keep the last command, try the next cycle
          }
          report.failure = consecutive_timeouts >= cfg.max_consecutive_timeouts
                               ? fmt::format("{} lost replies in a row: {}", consecutive_timeouts, r.error().message())
                               : r.error().message();
          break;
        }
        consecutive_timeouts = 0;
        if (experiment.finished()) break;
      }
      if (report.cycles > HostCost::kHostCostWarmup) {
        const auto to = process_cost_now();
        report.host.cycles = report.cycles - HostCost::kHostCostWarmup;
        report.host.cpu_s = to.cpu_s - host_from.cpu_s;
        report.host.voluntary_switches = to.voluntary_switches - host_from.voluntary_switches;
        report.host.involuntary_switches = to.involuntary_switches - host_from.involuntary_switches;
      }
      report.stale_samples = experiment.stale_samples();
      report.controller_not_a_number = experiment.controller_not_a_number();
      report.refused_outputs = experiment.refused_outputs();
      if (report.refused_outputs > 0 && !report.failure.empty()) {
        const auto [left, right] = experiment.refused_powers();
        report.failure += fmt::format(" (left {}, right {})", left, right);
      }
      report.helper = experiment.helper_active();
      report.helper_samples_lost = experiment.helper_samples_lost();
      report.helper_samples_skipped = experiment.helper_samples_skipped();
      report.watchdog_samples = experiment.watchdog_samples();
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
    const int keep = experiment.config().keep_helper_on_signal;
    auto stopped = experiment.stop_motors(/*end_helper=*/!(keep != 0 && report.signal == keep));
    report.motors_stopped = stopped.ok();
    if (!stopped) report.stop_failure = stopped.error().message();
  } catch (...) {
    report.stop_failure = "internal error while stopping the motors";
  }
  return report;
}

}  // namespace nxtloop::daemon
