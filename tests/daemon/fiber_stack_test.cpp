// SPDX-License-Identifier: GPL-3.0-or-later
// How much of a fiber's stack (protocol/fiber_loop.hpp) a student's fuzzy system can use: a
// controller at every limit control/fuzzylite_controller.hpp sets (FuzzyliteLimits: the
// most terms, rules, rule depth, formula depth, resolution x conclusions, within the most
// bytes), evaluated on a fiber, and a whole classroom run with it on a fiber of its own
// (set-up and probe, the laws' clone of the controller, the cycles against the in-process
// emulated brick, the stop), as nxtloopd runs a robot. Each deepest use (the loop's
// Stats::stack_high_water) must stay under a quarter of the fiber's stack: a change to the
// limits, to the stack's size or to the code on the cycle's path that makes it unsafe fails
// here. The figures are printed (kDefaultFiberStackBytes's comment and protocol/README.md
// quote them).
#include <fl/Headers.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>

#include "control/fuzzylite_controller.hpp"
#include "daemon/loop/controller_choice.hpp"
#include "daemon/loop/experiment.hpp"
#include "daemon/loop/run_loop.hpp"
#include "daemon/loop/telemetry.hpp"
#include "protocol/brick_client.hpp"
#include "protocol/clock.hpp"
#include "protocol/fiber_loop.hpp"
#include "sim/memory_link.hpp"

namespace nxtloop::daemon {
namespace {

using Limits = control::FuzzyliteLimits;

// The depth of fuzzylite's trees, counted as the limits count them ("x" and "error is a"
// are 1 level).
int depth(const fl::Function::Node* n) {
  return n == nullptr ? 0 : 1 + std::max(depth(n->left.get()), depth(n->right.get()));
}
int depth(const fl::Expression* e) {
  if (e == nullptr) return 0;
  if (e->type() != fl::Expression::Operator) return 1;
  const auto* op = static_cast<const fl::Operator*>(e);
  return 1 + std::max(depth(op->left), depth(op->right));
}
int formula_depth(const std::string& formula) {
  fl::Function f{"f", formula};
  f.load();
  return depth(f.root());
}

// A Function's formula exactly Limits::kMostFormulaDepth levels deep: `outer` with X in the
// place of its deepest leaf, and X a chain of additions of zero, ((x + 0) + 0) ..., as long
// as the limit lets it be. Its value is outer's at x.
std::string deep_formula(const std::string& outer) {
  const auto at = outer.find('X');
  const auto with = [&](const std::string& inner) { return outer.substr(0, at) + inner + outer.substr(at + 1); };
  std::string chain = "x";
  while (formula_depth(with("(" + chain + "+0)")) <= Limits::kMostFormulaDepth) chain = "(" + chain + "+0)";
  return with(chain);
}

// The term names: tN triangles over the range, the rest deep Functions (fN).
struct Variable {
  std::string header;  // "InputVariable: error" ...
  double lo, hi;
  int triangles;
  std::vector<std::string> functions;
};

std::string variable_fll(const Variable& v) {
  std::string s = v.header + "\n  enabled: true\n  range: " + fl::Op::str(v.lo) + " " + fl::Op::str(v.hi) +
                  "\n  lock-range: false\n";
  const double step = (v.hi - v.lo) / (v.triangles - 1);
  for (int i = 0; i < v.triangles; ++i) {
    const double c = v.lo + step * i;
    s += "  term: t" + std::to_string(i) + " Triangle " + fl::Op::str(c - step) + " " + fl::Op::str(c) + " " +
         fl::Op::str(c + step) + "\n";
  }
  for (std::size_t i = 0; i < v.functions.size(); ++i) {
    s += "  term: f" + std::to_string(i) + " Function " + v.functions[i] + "\n";
  }
  return s;
}

// The controller at every limit: 32 terms a variable (two of each input's and the output's
// are Functions at the deepest formula the limit allows), 128 rules of one conclusion each,
// some of them at the deepest antecedent (their deepest propositions on the Functions: the
// recursion of the condition and the formula's at once), the rest cover the ranges, and a
// Centroid at the highest resolution that the resolution x conclusions bound lets 128 rules
// have; within the most bytes.
std::string at_limits_fll() {
  const int terms = static_cast<int>(Limits::kMostTerms);
  const int rules = static_cast<int>(Limits::kMostRules);
  const int resolution =
      static_cast<int>(std::min<long>(Limits::kMostResolution, Limits::kMostResolutionTimesConclusions / rules));
  const std::string in_fn = deep_formula("max(0,1-fabs(X)/90)");
  const std::string out_fn = deep_formula("max(0,1-fabs(X-20)/40)");
  const int triangles = terms - 2;
  std::string s = "Engine: at_limits\n";
  s += variable_fll({"InputVariable: error", -180, 180, triangles, {in_fn, in_fn}});
  s += variable_fll({"InputVariable: rate", -720, 720, triangles, {in_fn, in_fn}});
  s += variable_fll({"OutputVariable: u", -100, 100, triangles, {out_fn, out_fn}});
  s += "  aggregation: Maximum\n  defuzzifier: Centroid " + std::to_string(resolution) +
       "\n  default: 0\n  lock-previous: false\n";
  s += "RuleBlock: limits\n  enabled: true\n  conjunction: Minimum\n  disjunction: Maximum\n"
       "  implication: Minimum\n  activation: General\n";
  // The deep rules: Limits::kMostRuleDepth propositions chained by one connective (one
  // level each), the first two and the last two on the Functions (fuzzylite's tree leans
  // one way or the other: its deepest leaves are at one end of the chain).
  const int deep_rules = 16;
  const int propositions = Limits::kMostRuleDepth;
  int written = 0;
  for (int r = 0; r < deep_rules; ++r, ++written) {
    const char* connective = r % 2 == 0 ? " and " : " or ";
    std::string rule = "if ";
    for (int p = 0; p < propositions; ++p) {
      const bool on_function = p < 2 || p >= propositions - 2;
      const std::string var = p % 2 == 0 ? "error" : "rate";
      const std::string term = on_function ? "f" + std::to_string(p % 2) : "t" + std::to_string((r + p) % triangles);
      if (p > 0) rule += connective;
      rule += var + " is " + term;
    }
    rule += " then u is " + (r % 4 < 2 ? std::string{"f0"} : "t" + std::to_string(r % triangles));
    s += "  rule: " + rule + "\n";
  }
  // The rest: each triangle of each input to a triangle or a Function of the output (the
  // ranges covered), then pairs.
  for (int i = 0; written < rules; ++i, ++written) {
    const std::string out = i % 7 == 0 ? "f" + std::to_string(i % 2) : "t" + std::to_string((i * 11) % triangles);
    if (i < 2 * triangles) {
      s += "  rule: if " + std::string{i % 2 == 0 ? "error" : "rate"} + " is t" + std::to_string(i / 2) +
           " then u is " + out + "\n";
    } else {
      s += "  rule: if error is t" + std::to_string(i % triangles) + " and rate is t" +
           std::to_string((i * 7) % triangles) + " then u is " + out + "\n";
    }
  }
  return s;
}

// The text really is at the limits (fuzzylite's own trees), and loads.
TEST(FiberStack, TheAtLimitsControllerIsAtEveryLimitAndLoads) {
  const std::string text = at_limits_fll();
  EXPECT_LE(text.size(), Limits::kMostBytes);
  std::unique_ptr<fl::Engine> engine{fl::FllImporter{}.fromString(text)};
  ASSERT_EQ(engine->numberOfRuleBlocks(), 1u);
  const fl::RuleBlock* block = engine->getRuleBlock(0);
  EXPECT_EQ(block->numberOfRules(), Limits::kMostRules);
  int deepest_rule = 0;
  std::size_t longest_rule = 0;
  for (std::size_t i = 0; i < block->numberOfRules(); ++i) {
    const fl::Rule* r = block->getRule(i);
    ASSERT_TRUE(r->isLoaded()) << r->getText();
    deepest_rule = std::max(deepest_rule, depth(r->getAntecedent()->getExpression()));
    longest_rule = std::max(longest_rule, r->getText().size());
  }
  EXPECT_EQ(deepest_rule, Limits::kMostRuleDepth);
  EXPECT_LE(longest_rule, Limits::kMostRuleChars);
  int deepest_formula = 0;
  std::size_t longest_formula = 0;
  for (fl::Variable* v : engine->variables()) {
    EXPECT_EQ(v->numberOfTerms(), Limits::kMostTerms) << v->getName();
    for (std::size_t t = 0; t < v->numberOfTerms(); ++t) {
      if (const auto* f = dynamic_cast<const fl::Function*>(v->getTerm(t))) {
        deepest_formula = std::max(deepest_formula, depth(f->root()));
        longest_formula = std::max(longest_formula, f->getFormula().size());
      }
    }
  }
  EXPECT_EQ(deepest_formula, Limits::kMostFormulaDepth);
  EXPECT_LE(longest_formula, Limits::kMostFormulaChars);
  const auto* centroid = dynamic_cast<const fl::IntegralDefuzzifier*>(engine->getOutputVariable(0)->getDefuzzifier());
  ASSERT_NE(centroid, nullptr);
  EXPECT_LE(static_cast<long>(centroid->getResolution()) * static_cast<long>(Limits::kMostRules),
            Limits::kMostResolutionTimesConclusions);
  EXPECT_GT(static_cast<long>(centroid->getResolution() + 1) * static_cast<long>(Limits::kMostRules),
            Limits::kMostResolutionTimesConclusions);
  auto choice = controller_from_text("limits.fll", text);
  ASSERT_TRUE(choice.ok()) << choice.error();
  EXPECT_EQ(choice->file->rules(), static_cast<int>(Limits::kMostRules));
}

// Under a quarter of the fiber's stack, with the figure printed.
void expect_under_a_quarter(const char* what, const protocol::FiberLoop::Stats& s) {
  std::printf("[ figure   ] %s: %llu bytes of a fiber's %llu at the deepest\n", what,
              static_cast<unsigned long long>(s.stack_high_water), static_cast<unsigned long long>(s.stack_bytes));
  EXPECT_GT(s.stack_high_water, 0u);
  EXPECT_LT(s.stack_high_water, s.stack_bytes / 4) << what;
}

TEST(FiberStack, TheAtLimitsControllersEvaluationUsesUnderAQuarterOfTheStack) {
  auto choice = controller_from_text("limits.fll", at_limits_fll());
  ASSERT_TRUE(choice.ok()) << choice.error();
  auto controller = choice->file->clone();  // evaluated as a law evaluates its own clone
  protocol::FiberLoop loop;
  double sum = 0;
  loop.run([&] {
    // Over both inputs' ranges and past them.
    for (int i = 0; i <= 60; ++i) {
      for (int j = 0; j <= 60; ++j) sum += (*controller)(-200.0 + 400.0 * i / 60, -800.0 + 1600.0 * j / 60);
    }
  });
  EXPECT_EQ(controller->not_a_number(), 0u);
  expect_under_a_quarter("the at-limits controller's evaluation", loop.stats());
}

// One robot's whole run on a fiber, as nxtloopd's ClassroomRobot runs it: the Experiment
// made on the robot's thread, run_experiment on the loop (set-up, the probe, the laws'
// clones of the controller, the cycles, the stop), against the in-process emulated brick
// whose replies the fiber waits for on the loop.
protocol::FiberLoop::Stats whole_run(ExperimentKind kind) {
  auto choice = controller_from_text("limits.fll", at_limits_fll());
  EXPECT_TRUE(choice.ok()) << choice.error();
  if (!choice.ok()) return {};
  ExperimentConfig cfg;
  cfg.kind = kind;
  cfg.waypoints = {{1, 0}, {1, 1}};
  cfg.controller = *choice;
  cfg.max_cycles = 200;
  cfg.record_lateness = false;
  protocol::SteadyClock clock;
  sim::InProcessBrick emu{sim::InProcessBrickOptions{}, clock};
  protocol::BrickClient client{emu.link(), protocol::ClientOptions{protocol::Milliseconds{1000}, &clock}};
  EXPECT_TRUE(emu.link().waits_cooperatively());
  const auto csv = std::filesystem::temp_directory_path() /
                   ("nxtloop-fiber-stack-" + std::to_string(::getpid()) + "-" + std::to_string(static_cast<int>(kind)) +
                    ".csv");
  std::uint64_t rows = 0;
  auto writer = TelemetryWriter::open(csv.string(), [&](const TelemetryRow&) { ++rows; }, /*keep_rows=*/false);
  EXPECT_TRUE(writer.ok());
  if (!writer.ok()) return {};
  Experiment experiment{client, clock, cfg};
  std::atomic<int> stop{0};
  RunReport report;
  protocol::FiberLoop loop;
  loop.run([&] { report = run_experiment(experiment, clock, **writer, stop); }, "at-limits-robot");
  writer->reset();
  std::filesystem::remove(csv);
  EXPECT_TRUE(report.ok) << report.failure;
  EXPECT_GT(report.cycles, 0u);
  EXPECT_EQ(report.controller_not_a_number, 0u);
  return loop.stats();
}

TEST(FiberStack, AWholeRunWithTheAtLimitsControllerUsesUnderAQuarterOfTheStack) {
  expect_under_a_quarter("a whole orientation run with the at-limits controller", whole_run(ExperimentKind::Orientation));
  expect_under_a_quarter("a whole path run with the at-limits controller", whole_run(ExperimentKind::Path));
}

}  // namespace
}  // namespace nxtloop::daemon
