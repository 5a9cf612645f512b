// SPDX-License-Identifier: GPL-3.0-or-later
// A fuzzy system a student wrote, in fuzzylite's FLL or MATLAB's FIS text, as a Controller:
// loaded and checked with fuzzylite 6 (Debian's libfuzzylite-dev, GPL-3.0 like nxtloop) and
// evaluated by fuzzylite's own engine every cycle.
//
// The contract (control/README.md section 7): two inputs named `error` and `rate` (any order),
// one output (its name is free; `u` by convention), at least one rule, every rule loaded,
// an activation that allocates nothing (General, First, Last or Threshold), and an output at
// every point of the inputs' ranges and at every error from -180 to 180 degrees. Anything else is refused at load with
// the line of the text where fuzzylite or the check can tell it.
//
// In the loop: fuzzylite's Engine::process allocates nothing once its aggregated output has
// room for every rule's term (reserved at load, then warmed on a grid over the inputs'
// ranges), and costs 0.3-2 us (bench/control_bench.cpp, bench/README.md), so it runs on the cycle's path
// as it is, with no table in between: the loop's command is fuzzylite's answer, bit for bit.
// An answer that is not a number (no rule fired outside the ranges, and `default: nan`)
// becomes 0 and is counted.
//
// A file is text from a student, over the classroom's API too: its size, and so what loading
// and evaluating it can cost, is bounded (FuzzyliteLimits below, control/README.md section 7)
// before fuzzylite does any expensive work, and the whole check runs within a time budget.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "control/controller.hpp"

namespace fl {
class Engine;
class InputVariable;
class OutputVariable;
}  // namespace fl

namespace nxtloop::control {

enum class FuzzyFormat { Fll, Fis };

// fuzzylite's version ("6.0").
std::string fuzzylite_version();

class FuzzyliteController;

// The bounds on a controller's file (control/README.md section 7 has the table and the
// measurements). Each one is checked before the work it bounds: the text's on the text,
// before fuzzylite parses it; the rest right after fuzzylite's import, before any evaluation.
struct FuzzyliteLimits {
  // The whole text (a file given to --controller, or the API's text). The example files are
  // 0.9-2.3 KiB.
  static constexpr std::size_t kMostBytes = 16 * 1024;
  // One line, comments included. Every term and every rule is one line in both formats, and
  // fuzzylite parses a Function's formula recursively (it evaluates it once at import, and
  // copies and frees its tree recursively): a line bounds the formula's depth while fuzzylite
  // parses it, before the depth can be checked. 1024 levels take about 0.6 MiB of stack
  // (measured, about 560 bytes a level); a 16 KiB formula of 16 000 levels overflows 8 MiB.
  static constexpr std::size_t kMostLineChars = 1024;
  // The terms of one variable (input or output).
  static constexpr std::size_t kMostTerms = 32;
  // The rules of all the rule blocks together.
  static constexpr std::size_t kMostRules = 128;
  // A rule's text, and the depth of its antecedent's tree ("error is a" is 1 level, "error is
  // a and rate is b" 2; fuzzylite evaluates the tree recursively, every cycle).
  static constexpr std::size_t kMostRuleChars = 512;
  static constexpr int kMostRuleDepth = 16;
  // A Function term's formula, and the depth of its parsed tree ("x" is 1 level, "x + 1" 2;
  // fuzzylite evaluates it recursively at every membership, on the robot's 256 KiB fiber).
  static constexpr std::size_t kMostFormulaChars = 256;
  static constexpr int kMostFormulaDepth = 16;
  // An integral defuzzifier's resolution (Centroid, Bisector, the maxima): the points at which
  // it evaluates the output's aggregated terms, every cycle.
  static constexpr int kMostResolution = 1000;
  // What one evaluation costs an integral defuzzifier: its resolution times the terms the
  // rules activate (each rule's conclusions, summed; one a rule as a rule is usually written).
  static constexpr long kMostResolutionTimesConclusions = 20000;
  // The check's wall-clock time: fuzzylite's import and the evaluations on the coverage grid.
  static constexpr std::chrono::milliseconds kCheckBudget{2000};
  // The check's evaluations: a grid over the error (at least -180 to 180 degrees) and the rate.
  static constexpr int kCheckGrid = 41;
  static constexpr int kCheckEvaluations = kCheckGrid * kCheckGrid;
};

struct FuzzyliteLoad {
  std::unique_ptr<FuzzyliteController> controller;  // null when refused
  int line = 0;                                     // 1-based; 0: no one line to blame
  std::string error;                                // what is wrong and what is expected
};

class FuzzyliteController final : public Controller {
 public:
  // Parses and checks `text`; refused (a null controller, the line and the reason) when it
  // breaks the contract or a FuzzyliteLimits bound, or when the check runs past `budget` of
  // wall-clock time (steady_clock; tested between evaluations, so it overshoots by at most one
  // evaluation, which the limits bound). A budget of 0 always refuses.
  static FuzzyliteLoad load(std::string_view text, FuzzyFormat format,
                            std::chrono::nanoseconds budget = FuzzyliteLimits::kCheckBudget);
  ~FuzzyliteController() override;

  double operator()(double e, double r) noexcept override;
  std::unique_ptr<Controller> clone() const override;

  const std::string& engine_name() const noexcept { return engine_name_; }
  const std::string& output_name() const noexcept { return output_name_; }
  int rules() const noexcept { return rules_; }
  // The inputs' ranges, as the file gives them.
  double error_min() const noexcept { return error_min_; }
  double error_max() const noexcept { return error_max_; }
  double rate_min() const noexcept { return rate_min_; }
  double rate_max() const noexcept { return rate_max_; }
  // Answers that were not a number and became 0.
  std::uint64_t nan_outputs() const noexcept { return nan_outputs_; }
  std::uint64_t not_a_number() const noexcept override { return nan_outputs_; }

 private:
  FuzzyliteController(std::unique_ptr<fl::Engine> engine, bool warm);
  // Finds the variables, reserves the output's room and, with `warm`, evaluates the engine
  // once (a clone: load's coverage grid warms the first one).
  void bind(bool warm);

  std::unique_ptr<fl::Engine> engine_;
  fl::InputVariable* error_ = nullptr;
  fl::InputVariable* rate_ = nullptr;
  fl::OutputVariable* u_ = nullptr;
  std::string engine_name_;
  std::string output_name_;
  int rules_ = 0;
  std::size_t conclusions_ = 0;  // of the enabled rules: the most terms one evaluation activates
  double error_min_ = 0, error_max_ = 0, rate_min_ = 0, rate_max_ = 0;
  std::uint64_t nan_outputs_ = 0;
};

}  // namespace nxtloop::control
