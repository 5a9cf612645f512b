// SPDX-License-Identifier: GPL-3.0-or-later
// The controller on the command line, for students and for checking other tools:
//   nxtloop fuzzy    "e r" lines in, u* = Gu * FPD(Ge e, Gr r) lines out
//   nxtloop surface  the control surface on a grid (CSV, and a plot)
//   nxtloop export   the controller as fuzzylite FLL or MATLAB .fis
#pragma once

#include <cstdio>
#include <istream>
#include <string>

#include "control/fuzzy_pd.hpp"
#include "daemon/loop/controller_choice.hpp"

namespace nxtloop::daemon {

// Exit status 0, or 2 with "line N: ..." on err for a line that is not two numbers.
int run_fuzzy(const control::FuzzyPdParams& params, control::FuzzyPdMethod method, std::istream& in,
              std::FILE* out, std::FILE* err);

struct SurfaceOptions {
  int points = 61;     // per axis
  double span = 1.5;   // the grid covers |E|, |R| <= span * L
  std::string csv;     // required
  std::string plot;    // optional PNG
};
int run_surface(const control::FuzzyPdParams& params, control::FuzzyPdMethod method, const SurfaceOptions& options,
                std::FILE* out, std::FILE* err);

// The surface of any controller (daemon/loop/controller_choice.hpp) over the raw inputs the loop
// feeds: a file's over its inputs' ranges; the PID's over error +-180 degrees and rate
// +-span L / Gr (its integral reset at each point); the fuzzy PD's as run_surface draws it.
int run_controller_surface(const ControllerChoice& controller, const control::FuzzyPdParams& params,
                           control::FuzzyPdMethod method, const SurfaceOptions& options, std::FILE* out, std::FILE* err);

int run_export(const control::FuzzyPdParams& params, const std::string& format, const std::string& out_path,
               std::FILE* out, std::FILE* err);


}  // namespace nxtloop::daemon
