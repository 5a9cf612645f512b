// SPDX-License-Identifier: GPL-3.0-or-later
// The bounds on a controller's file (control/fuzzylite_controller.hpp, FuzzyliteLimits;
// control/README.md section 7): each one refused past it, naming the limit and the line, and
// before the work it bounds; a file at every limit at once accepted; the check's time budget;
// the examples still load. No test here asserts a wall-clock time.
// (fuzzylite_controller_test.cpp: a clone, warmed by one evaluation, allocates nothing.)
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "control/fuzzylite_controller.hpp"

namespace nxtloop::control {
namespace {

using Limits = FuzzyliteLimits;

// A file's parts, each a list of lines, put together in FLL.
struct Fll {
  std::vector<std::string> error_terms{"term: negative Ramp 0 -45", "term: zero Triangle -45 0 45",
                                       "term: positive Ramp 0 45"};
  std::vector<std::string> rate_terms{"term: negative Ramp 0 -400", "term: zero Triangle -400 0 400",
                                      "term: positive Ramp 0 400"};
  std::vector<std::string> u_terms{"term: negative Constant -50", "term: zero Constant 0", "term: positive Constant 50"};
  std::string defuzzifier = "WeightedAverage TakagiSugeno";
  std::string aggregation = "none";
  std::string implication = "none";
  std::string u_default = "0";
  std::vector<std::string> rules{"if error is negative then u is negative", "if error is zero then u is zero",
                                 "if error is positive then u is positive"};

  // A Mamdani system: triangles out, a centroid, minimum and maximum.
  Fll& mamdani(int resolution) {
    u_terms = {"term: negative Triangle -100 -50 0", "term: zero Triangle -50 0 50", "term: positive Triangle 0 50 100"};
    defuzzifier = "Centroid " + std::to_string(resolution);
    aggregation = "Maximum";
    implication = "Minimum";
    return *this;
  }

  std::string text() const {
    std::string s = "Engine: limits\nInputVariable: error\n  enabled: true\n  range: -180 180\n  lock-range: false\n";
    for (const auto& t : error_terms) s += "  " + t + "\n";
    s += "InputVariable: rate\n  enabled: true\n  range: -720 720\n  lock-range: false\n";
    for (const auto& t : rate_terms) s += "  " + t + "\n";
    s += "OutputVariable: u\n  enabled: true\n  range: -100 100\n  lock-range: false\n  aggregation: " + aggregation +
         "\n  defuzzifier: " + defuzzifier + "\n  default: " + u_default + "\n  lock-previous: false\n";
    for (const auto& t : u_terms) s += "  " + t + "\n";
    s += "RuleBlock: rules\n  enabled: true\n  conjunction: Minimum\n  disjunction: Maximum\n  implication: " +
         implication + "\n  activation: General\n";
    for (const auto& r : rules) s += "  rule: " + r + "\n";
    return s;
  }
};

int line_number(const std::string& text, const std::string& needle) {
  const auto at = text.find(needle);
  return at == std::string::npos ? -1 : 1 + static_cast<int>(std::count(text.begin(), text.begin() + at, '\n'));
}

// `n` operands joined by '+': a tree `n` levels deep.
std::string plus_chain(int n, const std::string& operand = "x") {
  std::string f = operand;
  for (int i = 1; i < n; ++i) f += "+" + operand;
  return f;
}

// `n` propositions joined by "and": a condition `n` levels deep.
std::string and_chain(int n, const std::string& proposition = "error is zero") {
  std::string r = proposition;
  for (int i = 1; i < n; ++i) r += " and " + proposition;
  return r;
}

// `f` applied `n` times to x: n + 1 levels.
std::string nested(int n, const std::string& f) {
  std::string s = "x";
  for (int i = 0; i < n; ++i) s = f + "(" + s + ")";
  return s;
}

void expect_refused(const std::string& text, FuzzyFormat format, int line, const std::vector<std::string>& says) {
  const auto load = FuzzyliteController::load(text, format);
  EXPECT_FALSE(load.controller);
  EXPECT_EQ(load.line, line) << load.error;
  for (const auto& s : says) EXPECT_NE(load.error.find(s), std::string::npos) << "'" << s << "' in: " << load.error;
  EXPECT_EQ(load.error.find('\n'), std::string::npos) << load.error;
  EXPECT_EQ(load.error.find("budget"), std::string::npos) << "refused by the clock, not by a limit: " << load.error;
}

void expect_loads(const std::string& text, FuzzyFormat format = FuzzyFormat::Fll) {
  // A generous budget: what is tested is the limits, not this machine's speed.
  const auto load = FuzzyliteController::load(text, format, std::chrono::seconds{60});
  EXPECT_TRUE(load.controller) << load.line << ": " << load.error;
}

TEST(FuzzyliteLimits, TheBaseFileLoads) { expect_loads(Fll{}.text()); }

// Issue 24's first attack: a formula of 1 500 terms (recursive in fuzzylite, every cycle, on
// the robot's 256 KiB fiber) is refused on its text, before fuzzylite parses it.
TEST(FuzzyliteLimits, AFormulaOf1500TermsIsRefusedOnItsLine) {
  Fll f;
  f.error_terms.push_back("term: deep Function " + plus_chain(1500));
  f.rules.push_back("if error is deep then u is zero");
  const auto text = f.text();
  expect_refused(text, FuzzyFormat::Fll, line_number(text, "term: deep"),
                 {"term 'deep'", "2999 characters", "a formula is at most 256"});
}

TEST(FuzzyliteLimits, AFormulaPastTheLengthOrTheDepthIsRefused) {
  Fll at;
  at.error_terms.push_back("term: flat Function " + plus_chain(Limits::kMostFormulaDepth));
  at.rules.push_back("if error is flat then u is zero");
  expect_loads(at.text());
  Fll deep = at;
  deep.error_terms.back() = "term: flat Function " + plus_chain(Limits::kMostFormulaDepth + 1);
  expect_refused(deep.text(), FuzzyFormat::Fll, line_number(deep.text(), "term: flat"),
                 {"term 'flat'", "17 levels deep", "at most 16 levels deep"});
  // Past the depth through the other operators too: unary minus, powers, functions.
  std::string powers = plus_chain(17);
  std::replace(powers.begin(), powers.end(), '+', '^');
  for (const std::string& formula : {std::string(16, '~') + "x", powers, nested(16, "sin")}) {
    SCOPED_TRACE(formula);
    Fll f = at;
    f.error_terms.back() = "term: flat Function " + formula;
    expect_refused(f.text(), FuzzyFormat::Fll, line_number(f.text(), "term: flat"), {"levels deep: a formula is at most 16"});
  }
  // In the output too.
  Fll out;
  out.u_terms.push_back("term: wavy Function " + plus_chain(20, "0*x"));
  out.rules.push_back("if rate is zero then u is wavy");
  expect_refused(out.text(), FuzzyFormat::Fll, line_number(out.text(), "term: wavy"), {"term 'wavy'", "levels deep"});
  // 257 characters, 2 levels deep (a long number).
  Fll longer = at;
  longer.error_terms.back() = "term: flat Function 0." + std::string(Limits::kMostFormulaChars - 3, '0') + "+x";
  ASSERT_EQ(longer.error_terms.back().size() - std::string{"term: flat Function "}.size(), 257u);
  expect_refused(longer.text(), FuzzyFormat::Fll, line_number(longer.text(), "term: flat"),
                 {"257 characters", "a formula is at most 256"});
}

// A FIS file's formula has no pre-check of its own: the line's length bounds it before
// fuzzylite parses it, and the formula's own limits hold after.
TEST(FuzzyliteLimits, AFisFormulaIsBoundedToo) {
  auto fis = [](const std::string& formula) {
    return "[System]\nName='t'\nType='sugeno'\nNumInputs=2\nNumOutputs=1\nNumRules=2\nAndMethod='min'\n"
           "OrMethod='max'\nImpMethod='prod'\nAggMethod='sum'\nDefuzzMethod='wtaver'\n\n"
           "[Input1]\nName='error'\nRange=[-180 180]\nNumMFs=2\nMF1='any':'trapmf',[-1000 -999 999 1000]\n"
           "MF2='f':'function',[" +
           formula +
           "]\n\n[Input2]\nName='rate'\nRange=[-720 720]\nNumMFs=1\nMF1='any':'trapmf',[-1000 -999 999 1000]\n\n"
           "[Output1]\nName='u'\nRange=[-100 100]\nNumMFs=1\nMF1='zero':'constant',[0]\n\n"
           "[Rules]\n1 1, 1 (1) : 1\n2 1, 1 (1) : 1\n";
  };
  expect_loads(fis("0*x"), FuzzyFormat::Fis);
  const auto deep = fis(plus_chain(17, "0*x"));
  expect_refused(deep, FuzzyFormat::Fis, line_number(deep, "MF2='f'"), {"term 'f'", "levels deep"});
  const auto longer = fis(plus_chain(100, "0*x"));
  expect_refused(longer, FuzzyFormat::Fis, line_number(longer, "MF2='f'"), {"399 characters", "at most 256"});
  const auto huge = fis(plus_chain(1500));
  expect_refused(huge, FuzzyFormat::Fis, line_number(huge, "MF2='f'"), {"a line is at most 1024"});
}

TEST(FuzzyliteLimits, ARulePastTheLengthOrTheDepthIsRefused) {
  Fll f;
  f.rules.push_back("if " + and_chain(Limits::kMostRuleDepth + 1) + " then u is zero");
  expect_refused(f.text(), FuzzyFormat::Fll, line_number(f.text(), and_chain(17)),
                 {"17 levels deep", "at most 16 levels deep"});
  // 600 characters, 1 level deep: hedges.
  Fll longer;
  std::string rule = "if error is ";
  while (rule.size() + 5 + std::string{"zero then u is zero"}.size() <= 600) rule += "very ";
  rule += "zero then u is zero";
  rule.insert(3, 600 - rule.size(), ' ');
  ASSERT_EQ(rule.size(), 600u);
  longer.rules.push_back(rule);
  expect_refused(longer.text(), FuzzyFormat::Fll, line_number(longer.text(), rule),
                 {"a rule of 600 characters", "a rule is at most 512"});
}

TEST(FuzzyliteLimits, TooManyTermsOrRulesAreRefused) {
  Fll terms;
  for (int i = 3; i < 33; ++i) terms.rate_terms.push_back(fmt::format("term: t{} Triangle -1 {} 800", i, i));
  const auto text = terms.text();
  expect_refused(text, FuzzyFormat::Fll, line_number(text, "term: t32 "),
                 {"input 'rate' has 33 terms", "a variable has at most 32"});
  Fll out;
  for (int i = 3; i < 33; ++i) out.u_terms.push_back(fmt::format("term: c{} Constant {}", i, i));
  expect_refused(out.text(), FuzzyFormat::Fll, line_number(out.text(), "term: c32 "),
                 {"output 'u' has 33 terms", "at most 32"});
  Fll rules;
  while (rules.rules.size() < Limits::kMostRules + 1) rules.rules.push_back("if rate is zero then u is zero");
  const auto many = rules.text();
  const int rule_129 = [&] {
    int seen = 0, line = 0;
    std::istringstream in{many};
    for (std::string l; std::getline(in, l);) {
      ++line;
      if (l.find("rule:") != std::string::npos && ++seen == 129) return line;
    }
    return -1;
  }();
  expect_refused(many, FuzzyFormat::Fll, rule_129, {"more than 128 rules", "at most 128"});
}

// Issue 24's second attack: `Centroid 100000000` ran the check for 35 minutes. Refused by the
// resolution's limit before any evaluation (the message is the limit's, not the budget's).
TEST(FuzzyliteLimits, AHugeResolutionIsRefusedBeforeAnyEvaluation) {
  for (const int resolution : {100000000, Limits::kMostResolution + 1, 0, -5}) {
    SCOPED_TRACE(resolution);
    const auto text = Fll{}.mamdani(resolution).text();
    expect_refused(text, FuzzyFormat::Fll, line_number(text, "defuzzifier:"),
                   {"defuzzifier Centroid with a resolution of " + std::to_string(resolution), "from 1 to 1000"});
  }
  for (const std::string d : {"Bisector", "MeanOfMaximum", "SmallestOfMaximum", "LargestOfMaximum"}) {
    Fll f = Fll{}.mamdani(0);
    f.defuzzifier = d + " 5000";
    expect_refused(f.text(), FuzzyFormat::Fll, line_number(f.text(), "defuzzifier:"), {d, "5000", "from 1 to 1000"});
  }
  expect_loads(Fll{}.mamdani(Limits::kMostResolution).text());
}

// Resolution times the rules' conclusions: 1000 x 20 is at the limit, 1000 x 21 past it, and
// a rule that names the output twice counts twice.
TEST(FuzzyliteLimits, ResolutionTimesConclusionsIsBounded) {
  Fll at = Fll{}.mamdani(Limits::kMostResolution);
  while (at.rules.size() < 20) at.rules.push_back("if rate is zero then u is zero");
  expect_loads(at.text());
  Fll past = at;
  past.rules.push_back("if rate is zero then u is zero");
  expect_refused(past.text(), FuzzyFormat::Fll, line_number(past.text(), "defuzzifier:"),
                 {"21 rule conclusions", "21000 points an evaluation, at most 20000"});
  Fll twice = at;
  twice.rules.back() = "if rate is zero then u is zero and u is positive";
  expect_refused(twice.text(), FuzzyFormat::Fll, line_number(twice.text(), "defuzzifier:"), {"21 rule conclusions"});
  Fll most_rules = Fll{}.mamdani(156);
  while (most_rules.rules.size() < 128) most_rules.rules.push_back("if rate is zero then u is zero");
  expect_loads(most_rules.text());  // 156 x 128 = 19 968
}

// `text` and comment lines up to `bytes` in all.
std::string padded(std::string text, std::size_t bytes) {
  while (text.size() < bytes) {
    const std::size_t k = std::min<std::size_t>(bytes - text.size(), 1000);  // the line, its newline too
    text += k == 1 ? std::string{"\n"} : "#" + std::string(k - 2, '-') + "\n";
  }
  return text;
}

TEST(FuzzyliteLimits, TheTextAndItsLinesAreBounded) {
  const std::string at = padded(Fll{}.text(), Limits::kMostBytes);
  ASSERT_EQ(at.size(), 16384u);
  expect_loads(at);
  const std::string past = padded(Fll{}.text(), Limits::kMostBytes + 1);
  ASSERT_EQ(past.size(), 16385u);
  expect_refused(past, FuzzyFormat::Fll, 0, {"16385 bytes", "at most 16384 bytes"});
  expect_refused(past, FuzzyFormat::Fis, 0, {"16385 bytes", "at most 16384 bytes"});
  // A line: 1024 characters, comment or not, and no more.
  const std::string base = Fll{}.text();
  expect_loads(base + "#" + std::string(Limits::kMostLineChars - 1, '-') + "\n");
  const std::string long_line = base + "#" + std::string(Limits::kMostLineChars, '-') + "\n";
  expect_refused(long_line, FuzzyFormat::Fll, line_number(long_line, "#-"), {"a line of 1025 characters", "at most 1024"});
}

// Every limit at once: 32 terms an input, 128 rules, one of them 512 characters and 16 levels
// deep, a formula of 256 characters 16 levels deep, a centroid of 156 points for 128 rules.
TEST(FuzzyliteLimits, AFileAtEveryLimitAtOnceLoads) {
  Fll f = Fll{}.mamdani(156);
  f.error_terms.clear();
  for (int i = 0; i < 32; ++i) {
    const int c = -180 + i * 360 / 31;
    f.error_terms.push_back(fmt::format("term: e{} Triangle {} {} {}", i, c - 12, c, c + 12));
  }
  // 1 + 14 products: 16 levels (the sum's 14 levels, then 0*x), 256 characters with the number.
  const std::string products = [] {
    std::string s;
    for (int i = 0; i < 14; ++i) s += "+0*x";
    return s;
  }();
  const std::string formula = "0.5" + std::string(Limits::kMostFormulaChars - 3 - products.size(), '0') + products;
  ASSERT_EQ(formula.size(), 256u);
  f.error_terms.back() = "term: e31 Function " + formula;
  while (f.rate_terms.size() < 32) f.rate_terms.push_back(fmt::format("term: r{} Triangle -800 0 800", f.rate_terms.size()));
  f.u_default = "0";
  f.rules.clear();
  for (int i = 0; i < 31; ++i) f.rules.push_back(fmt::format("if error is e{} then u is {}", i, i < 15 ? "negative" : i > 15 ? "positive" : "zero"));
  // 512 characters, 16 levels: 16 propositions, padded with spaces between the words.
  std::string deep = "if " + and_chain(16, "error is e15") + " then u is zero";
  deep.insert(3, Limits::kMostRuleChars - deep.size(), ' ');
  ASSERT_EQ(deep.size(), 512u);
  f.rules.push_back(deep);
  f.rules.push_back("if error is e31 then u is zero");
  while (f.rules.size() < Limits::kMostRules) f.rules.push_back("if rate is zero then u is zero");
  const std::string text = f.text();
  ASSERT_LE(text.size(), Limits::kMostBytes);
  const auto load = FuzzyliteController::load(text, FuzzyFormat::Fll, std::chrono::seconds{60});
  ASSERT_TRUE(load.controller) << load.line << ": " << load.error;
  EXPECT_EQ(load.controller->rules(), 128);
  const auto copy = load.controller->clone();
  for (double e = -180; e <= 180; e += 15) EXPECT_EQ((*copy)(e, 3), (*load.controller)(e, 3)) << e;
}

// The budget is tested before each evaluation: 0 always refuses, with its message.
TEST(FuzzyliteLimits, ACheckPastItsBudgetIsRefused) {
  const auto load = FuzzyliteController::load(Fll{}.text(), FuzzyFormat::Fll, std::chrono::nanoseconds{0});
  EXPECT_FALSE(load.controller);
  EXPECT_EQ(load.line, 0);
  EXPECT_NE(load.error.find("the check ran past its 0 s budget after 0 of 1681 evaluations: the controller is too "
                            "slow to evaluate every cycle"),
            std::string::npos)
      << load.error;
  // A negative budget is none.
  EXPECT_FALSE(FuzzyliteController::load(Fll{}.text(), FuzzyFormat::Fll, std::chrono::seconds{-1}).controller);
  // The limits come first: a file past one is refused by it, whatever the budget.
  const auto past = FuzzyliteController::load(Fll{}.mamdani(100000000).text(), FuzzyFormat::Fll, std::chrono::nanoseconds{0});
  EXPECT_NE(past.error.find("resolution"), std::string::npos) << past.error;
}

TEST(FuzzyliteLimits, TheExampleControllersLoad) {
  int loaded = 0;
  for (const auto& entry : std::filesystem::directory_iterator{NXTLOOP_EXAMPLES_DIR "/controllers"}) {
    const auto ext = entry.path().extension();
    if (ext != ".fll" && ext != ".fis") continue;
    SCOPED_TRACE(entry.path().string());
    std::ifstream in{entry.path()};
    std::stringstream text;
    text << in.rdbuf();
    const auto load = FuzzyliteController::load(text.str(), ext == ".fll" ? FuzzyFormat::Fll : FuzzyFormat::Fis);
    EXPECT_TRUE(load.controller) << load.line << ": " << load.error;
    ++loaded;
  }
  EXPECT_GE(loaded, 5);
}

// The figures of control/README.md section 7 (not a test: it asserts no time, and takes about
// 10 s): the check at the limits, where one evaluation costs most. Run with
//   build/tests/fuzzylite_controller_tests --gtest_also_run_disabled_tests
//       --gtest_filter='FuzzyliteLimits.DISABLED_TheCheckAtTheLimitsMeasured'
TEST(FuzzyliteLimits, DISABLED_TheCheckAtTheLimitsMeasured) {
  using Clock = std::chrono::steady_clock;
  // The costliest term a formula can be: 12 groups of 4 products, 16 levels, 215 characters,
  // 191 nodes (96 of them a variable that fuzzylite looks up by name).
  std::string heavy;
  for (int g = 0; g < 12; ++g) heavy += std::string{g ? "+" : ""} + "(x*x+x*x+x*x+x*x)";
  auto measure = [&](const std::string& what, const Fll& f, std::chrono::nanoseconds budget) {
    const std::string text = f.text();
    const auto t0 = Clock::now();
    const auto load = FuzzyliteController::load(text, FuzzyFormat::Fll, budget);
    const double s = std::chrono::duration<double>(Clock::now() - t0).count();
    int done = Limits::kCheckEvaluations;
    if (const auto at = load.error.find(" budget after "); at != std::string::npos) done = std::stoi(load.error.substr(at + 14));
    std::printf("%s: %zu bytes, check %.4f s, %s after %d evaluations: %.4f ms an evaluation\n", what.c_str(),
                text.size(), s, load.controller ? "accepted" : "refused", done, done ? 1e3 * s / done : 0.0);
    if (!load.controller && load.error.find("budget") == std::string::npos) std::printf("  %s\n", load.error.c_str());
    if (load.controller) {
      const auto c0 = Clock::now();
      const auto copy = load.controller->clone();
      std::printf("  clone(): %.3f ms\n", 1e3 * std::chrono::duration<double>(Clock::now() - c0).count());
    }
  };
  // Every rule fires everywhere (a rule that does not fire activates no term).
  auto heavy_out = [&](Fll f, int rules) {
    f.error_terms.push_back("term: all Rectangle -1000 1000");
    for (int i = 0; i < 8; ++i) f.u_terms.push_back(fmt::format("term: h{} Function {}", i, heavy));
    f.rules.clear();
    for (int i = 0; i < rules; ++i) f.rules.push_back(fmt::format("if {} then u is h{}", and_chain(2, "error is all"), i % 8));
    f.u_default = "0";
    return f;
  };
  measure("resolution 1000, 20 rules, formulas at the limit out", heavy_out(Fll{}.mamdani(1000), 20), Limits::kCheckBudget);
  measure("resolution 156, 128 rules, formulas at the limit out", heavy_out(Fll{}.mamdani(156), 128), Limits::kCheckBudget);
  auto triangles = [](int resolution, std::size_t rules) {
    Fll f = Fll{}.mamdani(resolution);
    f.error_terms.push_back("term: all Rectangle -1000 1000");
    f.rules.clear();
    while (f.rules.size() < rules) f.rules.push_back("if error is all and rate is zero then u is zero");
    return f;
  };
  measure("resolution 156, 128 rules, triangles out", triangles(156, 128), Limits::kCheckBudget);
  measure("resolution 1000, 20 rules, triangles out", triangles(1000, 20), Limits::kCheckBudget);
  measure("pd9-like, 3 rules, Takagi-Sugeno", Fll{}, Limits::kCheckBudget);
  // The slowest refusal of a text: 16 KiB of lines fuzzylite reads, its fault on the last one
  // (the line is found by parsing each prefix again, within the budget).
  std::string text = Fll{}.text();
  while (text.size() < Limits::kMostBytes - 80) text += "  enabled: true\n";
  text += "  rulee: if error is zero then u is zero\n";
  const auto t0 = Clock::now();
  const auto load = FuzzyliteController::load(text, FuzzyFormat::Fll);
  std::printf("a fault on the last of %zu lines: refused in %.3f s at line %d: %s\n",
              static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n')),
              std::chrono::duration<double>(Clock::now() - t0).count(), load.line, load.error.c_str());
}

}  // namespace
}  // namespace nxtloop::control
