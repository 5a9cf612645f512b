// SPDX-License-Identifier: GPL-3.0-or-later
// `nxtloop compare orientation|path --controllers A,B,...`: the same experiment on the
// emulated brick, with the same seed, once for each controller; one figure with every run
// (scripts/plot_compare.py) and a table: settle time, overshoot, final error, energy.
#pragma once

#include <atomic>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "daemon/cli/run_command.hpp"

namespace nxtloop::daemon {

struct CompareOptions {
  RunOptions run;                        // the experiment; its controller is replaced by each one
  std::vector<std::string> controllers;  // --controllers, as given
  std::string pid;                       // --pid, for the "pid" entry
  std::string out_dir = "compare";       // the runs' CSVs and the table (compare.csv)
  std::string plot;                      // the figure (default OUT_DIR/compare.png)
};

// One run's figures. Orientation: seconds until the error stays within 2 degrees, degrees
// past the target, the last error in degrees. Path: seconds until the last waypoint is
// reached, the farthest the robot strayed from the straight lines between the waypoints
// (centimetres), the last distance to the last waypoint (centimetres). Both: energy, the
// sum of (|power A| + |power B|) dt, in power-seconds.
struct CompareRow {
  std::string controller;
  std::string csv;
  bool ok = false;           // the run ended as a run should (its own end, motors stopped)
  double settle_s = NAN;     // NaN: did not settle / did not arrive
  double overshoot = 0;
  double final_error = 0;
  double energy = 0;
};
CompareRow measure_run(const ExperimentConfig& config, const std::vector<TelemetryRow>& rows);

// The table, aligned for a terminal.
std::string format_table(ExperimentKind kind, const std::vector<CompareRow>& rows);

// Exit status: 0 every run done and the figure drawn, 1 a run or the figure failed, 2 bad
// options (before any run).
int run_compare(const CompareOptions& options, const std::atomic<int>& stop_signal, std::FILE* out, std::FILE* err);

}  // namespace nxtloop::daemon
