// SPDX-License-Identifier: GPL-3.0-or-later
// `nxtloop run orientation|path`: one experiment, start to end, on one robot.
#pragma once

#include <atomic>
#include <cstdio>
#include <string>

#include "daemon/loop/experiment.hpp"
#include "daemon/loop/run_loop.hpp"
#include "sim/fault_plan.hpp"

namespace nxtloop::daemon {

struct RunOptions {
  ExperimentConfig experiment;
  std::string brick = "emu";
  std::string clock = "";  // "sim" or "real"; empty: sim for emu, real otherwise
  std::string csv;
  std::string plot;
  int timeout_ms = 1000;
  // The in-process emulated brick (--brick emu).
  std::string emu_latency = "usb";
  std::string robot_file;
  double emu_heading_deg = 0.0;
  std::uint64_t seed = 1;
  sim::FaultPlan emu_faults;  // for tests of the failsafe
  bool progress = true;  // a live line on standard error when it is a terminal
  // The brick helper's .rxe (--helper-file); empty: the one built with nxtloop.
  std::string helper_file;
};

// How an orientation run settled: the error's band is 2 degrees; settled_at is the first row
// from which the error stays in it (0: from the start; rows.size(): never).
struct Settling {
  double start_error_deg = 0;
  double final_error_deg = 0;
  double overshoot_deg = 0;  // the farthest past the target, against the start error's sign
  std::size_t settled_at = 0;
};
inline constexpr double kSettleBandDeg = 2.0;
Settling settling(const std::vector<TelemetryRow>& rows);

// The summary of a run, from its rows: final error, settling, overshoot, replies, lateness.
std::string summarize(const ExperimentConfig& config, const std::vector<TelemetryRow>& rows, const RunReport& report);

// What a run leaves, for a caller that goes on with it (nxtloop compare).
struct RunOutcome {
  std::vector<TelemetryRow> rows;
  RunReport report;
};

// Exit status: 0 done, 1 failed, 2 bad options, 128 + signal when stopped by one. With
// `outcome`, the rows and the report go there and the summary is not printed.
int run_run(const RunOptions& options, const std::atomic<int>& stop_signal, std::FILE* out, std::FILE* err,
            RunOutcome* outcome = nullptr);

}  // namespace nxtloop::daemon
