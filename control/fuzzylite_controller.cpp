// SPDX-License-Identifier: GPL-3.0-or-later
#include "control/fuzzylite_controller.hpp"

#include <fl/Headers.h>
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>
#include <optional>
#include <utility>
#include <vector>

namespace nxtloop::control {
namespace {

// fuzzylite's message without the source location it appends ("{at ::load() [line:336]}")
// and without its category ("[syntax error] ").
std::string what(const fl::Exception& e) {
  std::string s = e.getWhat();
  if (const auto at = s.find("\n{at"); at != std::string::npos) s.erase(at);
  if (const auto at = s.find("{at "); at != std::string::npos) s.erase(at);
  if (!s.empty() && s.front() == '[') {
    if (const auto close = s.find("] "); close != std::string::npos) s.erase(0, close + 2);
  }
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  for (auto& c : s) {
    if (c == '\n') c = ' ';
  }
  return s;
}

std::vector<std::string_view> split_lines(std::string_view text) {
  std::vector<std::string_view> lines;
  while (!text.empty()) {
    const auto nl = text.find('\n');
    lines.push_back(text.substr(0, nl));
    if (nl == std::string_view::npos) break;
    text.remove_prefix(nl + 1);
  }
  return lines;
}

// The first line (1-based) that holds `needle` once spaces are ignored at both ends; 0 if none.
int line_of(const std::vector<std::string_view>& lines, std::string_view needle) {
  for (std::size_t i = 0; i < lines.size(); ++i) {
    if (lines[i].find(needle) != std::string_view::npos) return static_cast<int>(i + 1);
  }
  return 0;
}

// The first line (1-based) that is `text` once spaces are trimmed at both ends; 0 if none.
int line_equal(const std::vector<std::string_view>& lines, std::string_view text) {
  for (std::size_t i = 0; i < lines.size(); ++i) {
    std::string_view l = lines[i];
    while (!l.empty() && (l.front() == ' ' || l.front() == '\t')) l.remove_prefix(1);
    while (!l.empty() && (l.back() == ' ' || l.back() == '\t' || l.back() == '\r')) l.remove_suffix(1);
    if (l == text) return static_cast<int>(i + 1);
  }
  return 0;
}

// The line of a FIS file's rule number `index` (0-based): the index-th line with text after
// [Rules] (fuzzylite turns the numbers into a rule's text, which the file does not hold).
int fis_rule_line(const std::vector<std::string_view>& lines, std::size_t index) {
  const int rules = line_equal(lines, "[Rules]");
  if (rules == 0) return 0;
  std::size_t seen = 0;
  for (std::size_t i = static_cast<std::size_t>(rules); i < lines.size(); ++i) {
    if (lines[i].find_first_not_of(" \t\r") == std::string_view::npos || lines[i].front() == '%') continue;
    if (seen++ == index) return static_cast<int>(i + 1);
  }
  return rules;
}

fl::Engine* import(std::string_view text, FuzzyFormat format) {
  const std::string s{text};
  if (format == FuzzyFormat::Fll) return fl::FllImporter().fromString(s);
  return fl::FisImporter().fromString(s);
}

// fuzzylite's importers name no line: the first line whose prefix of the text fails the same
// way is it (both importers read section by section and take a section at the end of the
// text as complete, so the prefix fails once it holds the faulty line).
// Each prefix is parsed again, within the check's budget (past it, no line is named).
int line_of_failure(const std::vector<std::string_view>& lines, FuzzyFormat format, const std::string& message,
                    std::chrono::steady_clock::time_point deadline) {
  std::string prefix;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    if (std::chrono::steady_clock::now() >= deadline) return 0;
    prefix.append(lines[i]).push_back('\n');
    try {
      std::unique_ptr<fl::Engine>{import(prefix, format)};
    } catch (const fl::Exception& e) {
      if (what(e) == message) return static_cast<int>(i + 1);
    } catch (...) {
    }
  }
  return 0;
}

// The line that declares input `name`.
int input_line(const std::vector<std::string_view>& lines, FuzzyFormat format, const std::string& name) {
  return line_equal(lines, format == FuzzyFormat::Fll ? "InputVariable: " + name : "Name='" + name + "'");
}

using Limits = FuzzyliteLimits;

struct Refusal {
  int line = 0;
  std::string error;
};

std::string_view trimmed(std::string_view l) {
  while (!l.empty() && (l.front() == ' ' || l.front() == '\t')) l.remove_prefix(1);
  while (!l.empty() && (l.back() == ' ' || l.back() == '\t' || l.back() == '\r')) l.remove_suffix(1);
  return l;
}

// An FLL line as fuzzylite's FllImporter reads it: up to a '#', trimmed.
std::string_view fll_content(std::string_view l) { return trimmed(l.substr(0, l.find('#'))); }

// The key of an FLL line ("term" of "term: a Ramp 0 1"), and its value, trimmed.
std::pair<std::string_view, std::string_view> fll_key_value(std::string_view l) {
  const std::string_view c = fll_content(l);
  const auto colon = c.find(':');
  if (colon == std::string_view::npos) return {};
  return {trimmed(c.substr(0, colon)), trimmed(c.substr(colon + 1))};
}

// The next word of `s` (spaces and tabs between words), removed from it.
std::string_view next_word(std::string_view& s) {
  s = trimmed(s);
  const auto end = s.find_first_of(" \t");
  const std::string_view w = s.substr(0, end);
  s = end == std::string_view::npos ? std::string_view{} : trimmed(s.substr(end));
  return w;
}

// The bounds that the text shows before fuzzylite parses it: every line's length (every term
// and rule is one line in both formats: this bounds how deep a formula can be while fuzzylite
// parses it, recursively), and in FLL a rule's text and a Function's formula, with their line.
std::optional<Refusal> check_text(const std::vector<std::string_view>& lines, FuzzyFormat format) {
  for (std::size_t i = 0; i < lines.size(); ++i) {
    std::string_view l = lines[i];
    if (!l.empty() && l.back() == '\r') l.remove_suffix(1);
    const int line = static_cast<int>(i + 1);
    if (format == FuzzyFormat::Fll) {
      const auto [key, value] = fll_key_value(l);
      if (key == "rule" && value.size() > Limits::kMostRuleChars) {
        return Refusal{line, fmt::format("a rule of {} characters: a rule is at most {}", value.size(),
                                         Limits::kMostRuleChars)};
      }
      if (key == "term") {
        std::string_view rest = value;
        const std::string_view name = next_word(rest);
        if (next_word(rest) == "Function" && rest.size() > Limits::kMostFormulaChars) {
          return Refusal{line, fmt::format("term '{}': a Function's formula of {} characters: a formula is at most {}",
                                           name, rest.size(), Limits::kMostFormulaChars)};
        }
      }
    }
    if (l.size() > Limits::kMostLineChars) {
      return Refusal{line, fmt::format("a line of {} characters: a line is at most {} (a rule at most {}, a "
                                       "Function's formula at most {})",
                                       l.size(), Limits::kMostLineChars, Limits::kMostRuleChars,
                                       Limits::kMostFormulaChars)};
    }
  }
  return std::nullopt;
}

// The depth of a Function's tree ("x" is 1), walked with a stack of its own: the tree is a
// student's, and the fiber that clones it has 256 KiB.
int tree_depth(const fl::Function::Node* root) {
  int most = 0;
  std::vector<std::pair<const fl::Function::Node*, int>> stack;
  if (root) stack.emplace_back(root, 1);
  while (!stack.empty()) {
    const auto [node, depth] = stack.back();
    stack.pop_back();
    most = std::max(most, depth);
    if (node->left) stack.emplace_back(node->left.get(), depth + 1);
    if (node->right) stack.emplace_back(node->right.get(), depth + 1);
  }
  return most;
}

// The depth of a rule's antecedent ("error is a" is 1), the same way.
int tree_depth(const fl::Expression* root) {
  int most = 0;
  std::vector<std::pair<const fl::Expression*, int>> stack;
  if (root) stack.emplace_back(root, 1);
  while (!stack.empty()) {
    const auto [e, depth] = stack.back();
    stack.pop_back();
    most = std::max(most, depth);
    if (e->type() == fl::Expression::Operator) {
      const auto* op = static_cast<const fl::Operator*>(e);
      if (op->left) stack.emplace_back(op->left, depth + 1);
      if (op->right) stack.emplace_back(op->right, depth + 1);
    }
  }
  return most;
}

// The line of a variable's term number `index` (0-based): its header's line if the term's
// cannot be told, 0 without a header.
int term_line(const std::vector<std::string_view>& lines, FuzzyFormat format, bool input, std::size_t variable,
              const std::string& name, std::size_t index) {
  const bool fll = format == FuzzyFormat::Fll;
  const int header = fll ? line_equal(lines, (input ? "InputVariable: " : "OutputVariable: ") + name)
                         : line_equal(lines, fmt::format("[{}{}]", input ? "Input" : "Output", variable + 1));
  if (header == 0) return 0;
  std::size_t seen = 0;
  for (std::size_t i = static_cast<std::size_t>(header); i < lines.size(); ++i) {
    const std::string_view l = fll ? fll_content(lines[i]) : trimmed(lines[i]);
    if (fll ? (l.starts_with("InputVariable:") || l.starts_with("OutputVariable:") || l.starts_with("RuleBlock:"))
            : l.starts_with("[")) {
      break;
    }
    const bool term = fll ? fll_key_value(l).first == "term" : l.starts_with("MF");
    if (term && seen++ == index) return static_cast<int>(i + 1);
  }
  return header;
}

// The line of rule number `index` (0-based) of the whole file.
int rule_line(const std::vector<std::string_view>& lines, FuzzyFormat format, std::size_t index) {
  if (format == FuzzyFormat::Fis) return fis_rule_line(lines, index);
  std::size_t seen = 0;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    if (fll_key_value(lines[i]).first == "rule" && seen++ == index) return static_cast<int>(i + 1);
  }
  return 0;
}

// The bounds on what fuzzylite read, right after its import and before any evaluation: the
// terms, the rules, the formulas, the defuzzifier's resolution and what it costs.
std::optional<Refusal> check_engine(const fl::Engine& engine, const std::vector<std::string_view>& lines,
                                    FuzzyFormat format) {
  const bool fll = format == FuzzyFormat::Fll;
  for (const bool input : {true, false}) {
    const std::size_t count = input ? engine.numberOfInputVariables() : engine.numberOfOutputVariables();
    for (std::size_t v = 0; v < count; ++v) {
      const fl::Variable* var = input ? static_cast<const fl::Variable*>(engine.getInputVariable(v))
                                      : static_cast<const fl::Variable*>(engine.getOutputVariable(v));
      const char* kind = input ? "input" : "output";
      if (var->numberOfTerms() > Limits::kMostTerms) {
        return Refusal{term_line(lines, format, input, v, var->getName(), Limits::kMostTerms),
                       fmt::format("{} '{}' has {} terms: a variable has at most {}", kind, var->getName(),
                                   var->numberOfTerms(), Limits::kMostTerms)};
      }
      for (std::size_t t = 0; t < var->numberOfTerms(); ++t) {
        const auto* f = dynamic_cast<const fl::Function*>(var->getTerm(t));
        if (f == nullptr) continue;
        const int line = term_line(lines, format, input, v, var->getName(), t);
        const std::string formula = f->getFormula();
        if (formula.size() > Limits::kMostFormulaChars) {
          return Refusal{line, fmt::format("term '{}': a Function's formula of {} characters: a formula is at most {}",
                                           f->getName(), formula.size(), Limits::kMostFormulaChars)};
        }
        if (const int depth = tree_depth(f->root()); depth > Limits::kMostFormulaDepth) {
          return Refusal{line, fmt::format("term '{}': a Function's formula {} levels deep: a formula is at most {} "
                                           "levels deep",
                                           f->getName(), depth, Limits::kMostFormulaDepth)};
        }
      }
    }
  }
  std::size_t rules = 0;
  long conclusions = 0;
  for (std::size_t b = 0; b < engine.numberOfRuleBlocks(); ++b) {
    const fl::RuleBlock* block = engine.getRuleBlock(b);
    for (std::size_t i = 0; i < block->numberOfRules(); ++i, ++rules) {
      const fl::Rule* rule = block->getRule(i);
      if (rules == Limits::kMostRules) {
        return Refusal{rule_line(lines, format, rules), fmt::format("more than {} rules: a controller has at most {}",
                                                                    Limits::kMostRules, Limits::kMostRules)};
      }
      const std::string text = rule->getText();
      const int line = fll ? line_of(lines, text) : fis_rule_line(lines, i);
      if (text.size() > Limits::kMostRuleChars) {
        return Refusal{line, fmt::format("a rule of {} characters: a rule is at most {}", text.size(),
                                         Limits::kMostRuleChars)};
      }
      const int depth = rule->getAntecedent() ? tree_depth(rule->getAntecedent()->getExpression()) : 0;
      if (depth > Limits::kMostRuleDepth) {
        return Refusal{line, fmt::format("rule '{}': its condition is {} levels deep: a rule's condition is at most "
                                         "{} levels deep",
                                         text, depth, Limits::kMostRuleDepth)};
      }
      if (block->isEnabled() && rule->getConsequent()) {
        conclusions += static_cast<long>(rule->getConsequent()->conclusions().size());
      }
    }
  }
  for (std::size_t v = 0; v < engine.numberOfOutputVariables(); ++v) {
    const auto* d = dynamic_cast<const fl::IntegralDefuzzifier*>(engine.getOutputVariable(v)->getDefuzzifier());
    if (d == nullptr) continue;
    const int line = fll ? line_of(lines, "defuzzifier:") : line_of(lines, "DefuzzMethod");
    const int resolution = d->getResolution();
    if (resolution < 1 || resolution > Limits::kMostResolution) {
      return Refusal{line, fmt::format("defuzzifier {} with a resolution of {}: the resolution is from 1 to {}",
                                       d->className(), resolution, Limits::kMostResolution)};
    }
    if (static_cast<long>(resolution) * conclusions > Limits::kMostResolutionTimesConclusions) {
      return Refusal{line, fmt::format("defuzzifier {} with a resolution of {} and {} rule conclusions: {} points an "
                                       "evaluation, at most {} (resolution times conclusions; e.g. a resolution of "
                                       "{} for {} rules)",
                                       d->className(), resolution, conclusions,
                                       static_cast<long>(resolution) * conclusions,
                                       Limits::kMostResolutionTimesConclusions,
                                       Limits::kMostResolutionTimesConclusions / std::max(conclusions, 1L),
                                       conclusions)};
    }
  }
  return std::nullopt;
}

// "2 s", "1 ms", "0 s".
std::string budget_text(std::chrono::nanoseconds budget) {
  const double s = std::chrono::duration<double>(budget).count();
  return s >= 1 || s == 0 ? fmt::format("{:g} s", s) : fmt::format("{:g} ms", s * 1e3);
}

}  // namespace

std::string fuzzylite_version() { return fl::fuzzylite::version(); }

FuzzyliteController::FuzzyliteController(std::unique_ptr<fl::Engine> engine, bool warm) : engine_(std::move(engine)) {
  bind(warm);
}

FuzzyliteController::~FuzzyliteController() = default;

void FuzzyliteController::bind(bool warm) {
  error_ = engine_->getInputVariable("error");
  rate_ = engine_->getInputVariable("rate");
  u_ = engine_->getOutputVariable(0);
  engine_name_ = engine_->getName();
  output_name_ = u_->getName();
  rules_ = 0;
  conclusions_ = 0;
  for (std::size_t i = 0; i < engine_->numberOfRuleBlocks(); ++i) {
    const fl::RuleBlock* block = engine_->getRuleBlock(i);
    if (!block->isEnabled()) continue;
    rules_ += static_cast<int>(block->numberOfRules());
    for (std::size_t r = 0; r < block->numberOfRules(); ++r) {
      if (const fl::Consequent* c = block->getRule(r)->getConsequent()) conclusions_ += c->conclusions().size();
    }
  }
  error_min_ = error_->getMinimum(), error_max_ = error_->getMaximum();
  rate_min_ = rate_->getMinimum(), rate_max_ = rate_->getMaximum();
  // Room for every rule's activated term (a rule can name the output more than once: each
  // conclusion is one), so that process() never grows the vector in the loop.
  u_->fuzzyOutput()->terms().reserve(std::max(static_cast<std::size_t>(4 * rules_), conclusions_) + 16);
  // Nothing else in an evaluation allocates but a Function's table of variables, which its
  // clone copies: one evaluation is enough for a clone (run on the robot's fiber, so it costs
  // what one cycle does), where a 21 x 21 grid used to be; load's coverage grid warms the first.
  if (warm) {
    error_->setValue((error_min_ + error_max_) / 2);
    rate_->setValue((rate_min_ + rate_max_) / 2);
    try {
      engine_->process();
    } catch (const fl::Exception&) {
    }
  }
  engine_->restart();
}

FuzzyliteLoad FuzzyliteController::load(std::string_view text, FuzzyFormat format, std::chrono::nanoseconds budget) {
  const auto start = std::chrono::steady_clock::now();
  budget = std::clamp<std::chrono::nanoseconds>(budget, std::chrono::nanoseconds{0}, std::chrono::hours{24});
  const auto deadline = start + budget;
  // A rule that does not load is reported below, not logged; fuzzylite's flag is a plain
  // global, set once before any engine exists.
  static std::once_flag quiet;
  std::call_once(quiet, [] { fl::fuzzylite::setLogging(false); });
  FuzzyliteLoad out;
  auto refuse = [&](int line, std::string error) {
    out.line = line;
    out.error = std::move(error);
    return std::move(out);
  };
  // The bounds before fuzzylite parses the text, then after (FuzzyliteLimits): the parse is
  // linear in the text but recursive in a formula's depth, which the line's length bounds.
  if (text.size() > Limits::kMostBytes) {
    return refuse(0, fmt::format("{} bytes: a controller's text is at most {} bytes (16 KiB)", text.size(),
                                 Limits::kMostBytes));
  }
  const auto lines = split_lines(text);
  if (auto bad = check_text(lines, format)) return refuse(bad->line, std::move(bad->error));
  std::unique_ptr<fl::Engine> engine;
  try {
    engine.reset(import(text, format));
  } catch (const fl::Exception& e) {
    const std::string message = what(e);
    std::string hint;
    if (message.find("constructor of Term") != std::string::npos) {
      hint = ": expected one of fuzzylite's terms:";
      for (const auto& name : fl::FactoryManager::instance()->term()->available()) {
        if (!name.empty()) hint += " " + name;
      }
    }
    return refuse(line_of_failure(lines, format, message, deadline), message + hint);
  } catch (const std::exception& e) {
    return refuse(0, e.what());
  }
  if (auto bad = check_engine(*engine, lines, format)) return refuse(bad->line, std::move(bad->error));
  const char* expected = "a controller has two inputs, error and rate, and one output";
  // The inputs: error and rate, nothing else.
  for (std::size_t i = 0; i < engine->numberOfInputVariables(); ++i) {
    const std::string name = engine->getInputVariable(i)->getName();
    if (name != "error" && name != "rate") {
      return refuse(input_line(lines, format, name),
                    fmt::format("input '{}' is not one nxtloop feeds: {}", name, expected));
    }
  }
  for (const char* name : {"error", "rate"}) {
    if (!engine->hasInputVariable(name)) {
      return refuse(0, fmt::format("no input named '{}': {}", name, expected));
    }
  }
  if (engine->numberOfInputVariables() != 2) {  // one of them twice
    return refuse(0, fmt::format("{} inputs: {}", engine->numberOfInputVariables(), expected));
  }
  if (engine->numberOfOutputVariables() != 1) {
    const int line = engine->numberOfOutputVariables() > 1
                         ? line_of(lines, format == FuzzyFormat::Fll
                                              ? "OutputVariable: " + engine->getOutputVariable(1)->getName()
                                              : std::string{"[Output2]"})
                         : 0;
    return refuse(line, fmt::format("{} outputs: {}", engine->numberOfOutputVariables(), expected));
  }
  // The rules: at least one, and each one loaded (fuzzylite drops a rule it cannot parse
  // and goes on; here that is an error, with the rule's line and fuzzylite's reason).
  std::size_t rules = 0;
  for (std::size_t b = 0; b < engine->numberOfRuleBlocks(); ++b) {
    fl::RuleBlock* block = engine->getRuleBlock(b);
    for (std::size_t i = 0; i < block->numberOfRules(); ++i) {
      fl::Rule* rule = block->getRule(i);
      if (rule->isLoaded()) continue;
      std::string why = "it does not parse";
      try {
        rule->load(engine.get());
      } catch (const fl::Exception& e) {
        why = what(e);
      }
      return refuse(format == FuzzyFormat::Fll ? line_of(lines, rule->getText()) : fis_rule_line(lines, i),
                    fmt::format("rule '{}': {}", rule->getText(), why));
    }
    if (!block->isEnabled()) continue;
    rules += block->numberOfRules();
    // fuzzylite 6's Highest, Lowest and Proportional activations build a container on every
    // evaluation; General, First, Last and Threshold allocate nothing.
    if (const fl::Activation* a = block->getActivation()) {
      const std::string name = a->className();
      if (name != "General" && name != "First" && name != "Last" && name != "Threshold") {
        return refuse(format == FuzzyFormat::Fll ? line_of(lines, "activation: " + name) : 0,
                      fmt::format("activation {} allocates memory at every evaluation in fuzzylite 6, which the "
                                  "loop must not: expected General (the default), First, Last or Threshold",
                                  name));
      }
    }
  }
  if (rules == 0) {
    const int line = format == FuzzyFormat::Fll ? line_of(lines, "RuleBlock:") : line_of(lines, "[Rules]");
    return refuse(line, "no rules: the rule block is empty or missing (expected at least one rule, e.g. "
                        "'rule: if error is positive then u is positive')");
  }
  if (std::string status; !engine->isReady(&status)) {
    std::string first = status.substr(0, status.find('\n'));
    while (!first.empty() && (first.front() == '-' || first.front() == ' ')) first.erase(0, 1);
    return refuse(0, "fuzzylite: the engine is not ready: " + first);
  }
  for (std::size_t i = 0; i < 2; ++i) {
    const fl::InputVariable* v = engine->getInputVariable(i);
    if (!(v->getMinimum() < v->getMaximum()) || !std::isfinite(v->range())) {
      return refuse(input_line(lines, format, v->getName()),
                    fmt::format("input '{}' has the range [{}, {}]: expected a finite range, minimum below maximum",
                                v->getName(), v->getMinimum(), v->getMaximum()));
    }
  }
  out.controller.reset(new FuzzyliteController(std::move(engine), false));
  // An output at every point of the ranges, and at every error the loop feeds (+-180
  // degrees): a hole would stop the robot there (0) without the student knowing why. The
  // grid also warms the engine. Within the budget, tested before each evaluation: the limits
  // above bound one evaluation, so the check overshoots by at most one.
  FuzzyliteController& c = *out.controller;
  const double e_lo = std::min(c.error_min_, -180.0), e_hi = std::max(c.error_max_, 180.0);
  constexpr int n = Limits::kCheckGrid - 1;
  int evaluations = 0;
  for (int i = 0; i <= n; ++i) {
    for (int j = 0; j <= n; ++j) {
      if (std::chrono::steady_clock::now() >= deadline) {
        out.controller.reset();
        return refuse(0, fmt::format("the check ran past its {} budget after {} of {} evaluations: the controller "
                                     "is too slow to evaluate every cycle (the check allows {:.2g} ms an "
                                     "evaluation; fewer rules or a lower resolution make it faster)",
                                     budget_text(budget), evaluations, Limits::kCheckEvaluations,
                                     std::chrono::duration<double, std::milli>(budget).count() /
                                         Limits::kCheckEvaluations));
      }
      ++evaluations;
      const double e = e_lo + (e_hi - e_lo) * i / static_cast<double>(n);
      const double r = c.rate_min_ + (c.rate_max_ - c.rate_min_) * j / static_cast<double>(n);
      c.error_->setValue(e);
      c.rate_->setValue(r);
      double u = fl::nan;
      try {
        c.engine_->process();
        u = c.u_->getValue();
      } catch (const fl::Exception&) {
      }
      if (!std::isfinite(u)) {
        out.controller.reset();
        return refuse(0, fmt::format("no output at error = {:g}, rate = {:g} (no rule fires there): expected "
                                     "rules that cover the inputs' ranges and every error from -180 to 180 "
                                     "degrees, or a number as the output's default",
                                     e, r));
      }
    }
  }
  c.engine_->restart();
  c.nan_outputs_ = 0;
  return out;
}

double FuzzyliteController::operator()(double e, double r) noexcept {
  error_->setValue(e);
  rate_->setValue(r);
  double u = fl::nan;
  try {
    engine_->process();
    u = u_->getValue();
  } catch (...) {
  }
  if (!std::isfinite(u)) {
    ++nan_outputs_;
    return 0.0;
  }
  return u;
}

std::unique_ptr<Controller> FuzzyliteController::clone() const {
  return std::unique_ptr<Controller>{new FuzzyliteController(std::unique_ptr<fl::Engine>{engine_->clone()}, true)};
}

}  // namespace nxtloop::control
