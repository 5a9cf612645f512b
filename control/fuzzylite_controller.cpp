// SPDX-License-Identifier: GPL-3.0-or-later
#include "control/fuzzylite_controller.hpp"

#include <fl/Headers.h>
#include <fmt/format.h>

#include <algorithm>
#include <mutex>
#include <cmath>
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
int line_of_failure(const std::vector<std::string_view>& lines, FuzzyFormat format, const std::string& message) {
  std::size_t bytes = 0;
  for (const auto& l : lines) bytes += l.size() + 1;
  if (bytes > 64 * 1024) return 0;  // each prefix is parsed again: a classroom file is a few KiB
  std::string prefix;
  for (std::size_t i = 0; i < lines.size(); ++i) {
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

}  // namespace

std::string fuzzylite_version() { return fl::fuzzylite::version(); }

FuzzyliteController::FuzzyliteController(std::unique_ptr<fl::Engine> engine) : engine_(std::move(engine)) { bind(); }

FuzzyliteController::~FuzzyliteController() = default;

void FuzzyliteController::bind() {
  error_ = engine_->getInputVariable("error");
  rate_ = engine_->getInputVariable("rate");
  u_ = engine_->getOutputVariable(0);
  engine_name_ = engine_->getName();
  output_name_ = u_->getName();
  rules_ = 0;
  for (std::size_t i = 0; i < engine_->numberOfRuleBlocks(); ++i) {
    if (engine_->getRuleBlock(i)->isEnabled()) rules_ += static_cast<int>(engine_->getRuleBlock(i)->numberOfRules());
  }
  error_min_ = error_->getMinimum(), error_max_ = error_->getMaximum();
  rate_min_ = rate_->getMinimum(), rate_max_ = rate_->getMaximum();
  // Room for every rule's activated term (a rule can name the output more than once), so
  // that process() never grows the vector in the loop.
  u_->fuzzyOutput()->terms().reserve(static_cast<std::size_t>(4 * rules_ + 16));
  for (int i = 0; i <= 20; ++i) {
    for (int j = 0; j <= 20; ++j) {
      error_->setValue(error_min_ + (error_max_ - error_min_) * i / 20.0);
      rate_->setValue(rate_min_ + (rate_max_ - rate_min_) * j / 20.0);
      try {
        engine_->process();
      } catch (const fl::Exception&) {
      }
    }
  }
  engine_->restart();
}

FuzzyliteLoad FuzzyliteController::load(std::string_view text, FuzzyFormat format) {
  // A rule that does not load is reported below, not logged; fuzzylite's flag is a plain
  // global, set once before any engine exists.
  static std::once_flag quiet;
  std::call_once(quiet, [] { fl::fuzzylite::setLogging(false); });
  const auto lines = split_lines(text);
  FuzzyliteLoad out;
  auto refuse = [&](int line, std::string error) {
    out.line = line;
    out.error = std::move(error);
    return std::move(out);
  };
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
    return refuse(line_of_failure(lines, format, message), message + hint);
  } catch (const std::exception& e) {
    return refuse(0, e.what());
  }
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
  out.controller.reset(new FuzzyliteController(std::move(engine)));
  // An output at every point of the ranges, and at every error the loop feeds (+-180
  // degrees): a hole would stop the robot there (0) without the student knowing why.
  FuzzyliteController& c = *out.controller;
  const double e_lo = std::min(c.error_min_, -180.0), e_hi = std::max(c.error_max_, 180.0);
  for (int i = 0; i <= 40; ++i) {
    for (int j = 0; j <= 40; ++j) {
      const double e = e_lo + (e_hi - e_lo) * i / 40.0;
      const double r = c.rate_min_ + (c.rate_max_ - c.rate_min_) * j / 40.0;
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
  return std::unique_ptr<Controller>{new FuzzyliteController(std::unique_ptr<fl::Engine>{engine_->clone()})};
}

}  // namespace nxtloop::control
