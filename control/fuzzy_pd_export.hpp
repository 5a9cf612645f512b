// SPDX-License-Identifier: GPL-3.0-or-later
// The fuzzy PD controller as text other tools read: fuzzylite's FLL (aggregation none, so
// that the two zero-rules count separately, control/README.md section 1) and MATLAB's .fis
// (Sugeno, weighted average; trapezoids whose far shoulders make them ramps).
#pragma once

#include <string>

#include "control/fuzzy_pd.hpp"

namespace nxtloop::control {

// The whole controller u* = Gu FPD(Ge e, Gr r) on the raw inputs, as nxtloop's loop feeds a
// controller file (control/controller.hpp): inputs `error` and `rate` with their ramps at
// +-L/Ge and +-L/Gr, output `u` with singletons -Gu H, 0, +Gu H; the gains are also named in
// a comment. Loaded back with `--controller`, it gives the built-in controller's command.
std::string to_fll(const FuzzyPdParams& p);
std::string to_fis(const FuzzyPdParams& p);
// Null when the parameters can be written so, else why not (Ge and Gr must be positive).
const char* unexportable(const FuzzyPdParams& p);

// How far out the .fis trapezoids put their far shoulders, in units of L: the .fis
// controller equals the ramps for |E|, |R| up to this many times L.
inline constexpr double kFisShoulder = 1e6;

}  // namespace nxtloop::control
