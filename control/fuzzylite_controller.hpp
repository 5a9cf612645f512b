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
#pragma once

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

struct FuzzyliteLoad {
  std::unique_ptr<FuzzyliteController> controller;  // null when refused
  int line = 0;                                     // 1-based; 0: no one line to blame
  std::string error;                                // what is wrong and what is expected
};

class FuzzyliteController final : public Controller {
 public:
  static FuzzyliteLoad load(std::string_view text, FuzzyFormat format);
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
  explicit FuzzyliteController(std::unique_ptr<fl::Engine> engine);
  void bind();  // finds the variables, reserves the output's room, warms the engine

  std::unique_ptr<fl::Engine> engine_;
  fl::InputVariable* error_ = nullptr;
  fl::InputVariable* rate_ = nullptr;
  fl::OutputVariable* u_ = nullptr;
  std::string engine_name_;
  std::string output_name_;
  int rules_ = 0;
  double error_min_ = 0, error_max_ = 0, rate_min_ = 0, rate_max_ = 0;
  std::uint64_t nan_outputs_ = 0;
};

}  // namespace nxtloop::control
