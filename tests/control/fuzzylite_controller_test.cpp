// SPDX-License-Identifier: GPL-3.0-or-later
// A fuzzy system from FLL or FIS text as the loop's controller (control/fuzzylite_controller.hpp):
// the exported fuzzy PD answers what the built-in one does; files that break the contract
// are refused with the line to blame; an evaluation allocates nothing.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>

#include "control/fuzzy_pd_export.hpp"
#include "control/fuzzylite_controller.hpp"
#include "tests/support/counting_new.hpp"

namespace nxtloop::control {
namespace {

const FuzzyPdParams kOrientation{360, 360, 20, 0.3, 0.3};
const FuzzyPdParams kPath{360, 360, 4.7, 0.00025, 1.01};

void expect_same_as_built_in(const std::string& text, FuzzyFormat format, const FuzzyPdParams& p) {
  auto load = FuzzyliteController::load(text, format);
  ASSERT_TRUE(load.controller) << load.line << ": " << load.error;
  FuzzyPdController built_in{p};
  std::mt19937_64 rng{7};
  std::uniform_real_distribution<double> e{-180, 180}, r{-3 * p.L / p.Gr, 3 * p.L / p.Gr};
  for (int i = 0; i < 50000; ++i) {
    const double x = e(rng), y = r(rng);
    ASSERT_NEAR((*load.controller)(x, y), built_in(x, y), 1e-9) << "error " << x << " rate " << y;
  }
  EXPECT_EQ(load.controller->nan_outputs(), 0u);
  EXPECT_EQ(load.controller->rules(), 4);
}

TEST(FuzzyliteController, TheExportedFuzzyPdAnswersAsTheBuiltInOne) {
  for (const auto& p : {kOrientation, kPath}) {
    expect_same_as_built_in(to_fll(p), FuzzyFormat::Fll, p);
    expect_same_as_built_in(to_fis(p), FuzzyFormat::Fis, p);
  }
}

TEST(FuzzyliteController, AClonedControllerAnswersTheSame) {
  auto load = FuzzyliteController::load(to_fll(kOrientation), FuzzyFormat::Fll);
  ASSERT_TRUE(load.controller);
  auto copy = load.controller->clone();
  for (double e = -180; e <= 180; e += 7.5) EXPECT_EQ((*copy)(e, e * 3), (*load.controller)(e, e * 3));
}

TEST(FuzzyliteController, AnEvaluationAllocatesNothing) {
  auto load = FuzzyliteController::load(to_fll(kOrientation), FuzzyFormat::Fll);
  ASSERT_TRUE(load.controller);
  auto& c = *load.controller;
  double sum = 0;
  EXPECT_EQ(nxtloop::testing::allocations_in([&] {
              for (int i = 0; i < 10000; ++i) sum += c((i % 361) - 180.0, (i % 97) * 13.0 - 600.0);
            }),
            0);
  EXPECT_TRUE(std::isfinite(sum));
}

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

int line_number(const std::string& text, const std::string& needle) {
  const auto at = text.find(needle);
  return at == std::string::npos ? -1 : 1 + static_cast<int>(std::count(text.begin(), text.begin() + at, '\n'));
}

TEST(FuzzyliteController, BrokenFilesAreRefusedWithTheLineAndWhatIsExpected) {
  const std::string good = to_fll(kOrientation);
  const auto rate_start = good.find("InputVariable: rate"), rate_end = good.find("OutputVariable:");
  const std::string no_rate = good.substr(0, rate_start) + good.substr(rate_end);
  struct Case {
    const char* name;
    std::string text;
    int line;
    const char* says;
  };
  const std::string renamed = replaced(good, "InputVariable: rate", "InputVariable: speed");
  std::string no_rules = good;
  no_rules.erase(no_rules.find("  rule: "));
  const std::string bad_term = replaced(good, "term: positive Ramp -18 18", "term: positive Rampe -18 18");
  const std::string bad_rule = replaced(good, "if error is positive and rate is negative", "if error is positive and rate iss negative");
  const std::string twice = replaced(good, "OutputVariable: u", "InputVariable: error\n  range: -1 1\n  term: any Ramp -1 1\nOutputVariable: u");
  const std::string highest = replaced(good, "activation: General", "activation: Highest 2");
  const std::string bad_key = replaced(good, "  lock-range: false\n  term: negative Ramp 1200", "  lock-rang: false\n  term: negative Ramp 1200");
  std::string third = replaced(good, "OutputVariable: u", "InputVariable: heading\n  range: 0 360\n  term: any Ramp 0 360\nOutputVariable: u");
  const Case cases[] = {
      {"missing input", no_rate, 0, "no input named 'rate'"},
      {"wrong name", renamed, line_number(renamed, "InputVariable: speed"), "input 'speed' is not one nxtloop feeds"},
      {"empty rule block", no_rules, line_number(no_rules, "RuleBlock:"), "no rules"},
      {"unknown term", bad_term, line_number(bad_term, "Rampe"), "constructor of Term <Rampe> not registered: expected one of"},
      {"rule syntax", bad_rule, line_number(bad_rule, "rate iss"), "antecedent expected keyword <is>, but found <iss>"},
      {"unknown key", bad_key, line_number(bad_key, "lock-rang:"), "key <lock-rang> not recognized"},
      {"a third input", third, line_number(third, "InputVariable: heading"), "input 'heading' is not one nxtloop feeds"},
      {"not FLL at all", "hello\n", 1, "expected a colon"},
      {"an input twice", twice, 0, "3 inputs"},
      {"an activation that allocates", highest, line_number(highest, "activation: Highest"), "activation Highest allocates"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    ASSERT_GT(c.line, -1);
    auto load = FuzzyliteController::load(c.text, FuzzyFormat::Fll);
    EXPECT_FALSE(load.controller);
    EXPECT_EQ(load.line, c.line) << load.error;
    EXPECT_NE(load.error.find(c.says), std::string::npos) << load.error;
    EXPECT_EQ(load.error.find('\n'), std::string::npos) << load.error;
  }
}

TEST(FuzzyliteController, MamdaniWithACentroidAndFirstActivationAllocateNothingEither) {
  std::string text = to_fll(kOrientation);
  auto edit = [&](const std::string& a, const std::string& b) { text = replaced(text, a, b); };
  edit("aggregation: none", "aggregation: Maximum");
  edit("defuzzifier: WeightedAverage TakagiSugeno", "defuzzifier: Centroid 200");
  edit("implication: none", "implication: Minimum");
  edit("activation: General", "activation: First 4 0.0");
  edit("term: negative Constant -108", "term: negative Triangle -216 -108 0");
  edit("term: zero Constant 0", "term: zero Triangle -108 0 108");
  edit("term: positive Constant 108", "term: positive Triangle 0 108 216");
  auto load = FuzzyliteController::load(text, FuzzyFormat::Fll);
  ASSERT_TRUE(load.controller) << load.line << ": " << load.error;
  auto& c = *load.controller;
  double sum = 0;
  EXPECT_EQ(nxtloop::testing::allocations_in([&] {
              for (int i = 0; i < 5000; ++i) sum += c((i % 361) - 180.0, (i % 97) * 13.0 - 600.0);
            }),
            0);
  EXPECT_TRUE(std::isfinite(sum));
}

// A clone is warmed by one evaluation, not a grid (it is made on the robot's fiber, each
// run): its evaluations allocate nothing all the same, with Function terms (whose table of
// variables fuzzylite fills as it meets them: at import only the variables read so far, the
// rest at the first evaluation) and a rule of two conclusions.
TEST(FuzzyliteController, ACloneAllocatesNothingInTheLoopEither) {
  std::string text = to_fll(kOrientation);
  auto edit = [&](const std::string& a, const std::string& b) { text = replaced(text, a, b); };
  edit("aggregation: none", "aggregation: Maximum");
  edit("defuzzifier: WeightedAverage TakagiSugeno", "defuzzifier: Centroid 200");
  edit("implication: none", "implication: Minimum");
  edit("term: negative Constant -108", "term: negative Triangle -216 -108 0");
  edit("term: zero Constant 0", "term: zero Triangle -108 0 108");
  edit("term: positive Constant 108",
       "term: positive Triangle 0 108 216\n  term: bump Function max(0, 1 - abs(x) / 30) * (error * 0 + 1)");
  edit("term: positive Ramp -18 18", "term: positive Ramp -18 18\n  term: near Function max(0, 1 - abs(x) / 90)");
  text += "  rule: if error is near then u is bump\n  rule: if error is positive and rate is positive then u is positive and u is zero\n";
  auto load = FuzzyliteController::load(text, FuzzyFormat::Fll);
  ASSERT_TRUE(load.controller) << load.line << ": " << load.error;
  const auto copy = load.controller->clone();
  double sum = 0;
  EXPECT_EQ(nxtloop::testing::allocations_in([&] {
              for (int i = 0; i < 2000; ++i) sum += (*copy)((i % 361) - 180.0, (i % 97) * 13.0 - 600.0);
            }),
            0);
  EXPECT_TRUE(std::isfinite(sum));
  for (double e = -180; e <= 180; e += 7.5) EXPECT_EQ((*copy)(e, e * 3), (*load.controller)(e, e * 3)) << e;
}

TEST(FuzzyliteController, AHoleInTheRulesIsRefused) {
  // Only a positive error has a rule: a negative one gives no output (default nan).
  std::string text = to_fll(kOrientation);
  text.erase(text.find("  rule: if error is negative"));
  text.erase(text.find("  rule: if error is positive and rate is negative"));
  auto load = FuzzyliteController::load(text, FuzzyFormat::Fll);
  EXPECT_FALSE(load.controller);
  EXPECT_NE(load.error.find("no output at error = "), std::string::npos) << load.error;
}

TEST(FuzzyliteController, ABrokenFisIsRefusedWithItsLine) {
  const std::string good = to_fis(kOrientation);
  const std::string bad = replaced(good, "MF2='positive':'trapmf'", "MF2='positive':'trapmff'");
  auto load = FuzzyliteController::load(bad, FuzzyFormat::Fis);
  EXPECT_FALSE(load.controller);
  EXPECT_EQ(load.line, line_number(bad, "trapmff")) << load.error;
  EXPECT_NE(load.error.find("trapmff"), std::string::npos) << load.error;
  std::string bad_rule = good;
  bad_rule.replace(bad_rule.find("2 1, 2 (1) : 1"), 14, "2 3, 2 (1) : 1");  // input 2 has no third term
  load = FuzzyliteController::load(bad_rule, FuzzyFormat::Fis);
  EXPECT_FALSE(load.controller);
  EXPECT_EQ(load.line, line_number(bad_rule, "2 3, 2 (1) : 1")) << load.error;
  const std::string renamed = replaced(good, "Name='rate'", "Name='speed'");
  load = FuzzyliteController::load(renamed, FuzzyFormat::Fis);
  EXPECT_FALSE(load.controller);
  EXPECT_EQ(load.line, line_number(renamed, "Name='speed'")) << load.error;
}

}  // namespace
}  // namespace nxtloop::control
