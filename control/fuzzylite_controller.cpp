// SPDX-License-Identifier: GPL-3.0-or-later
#include "control/fuzzylite_controller.hpp"

#include <fl/Headers.h>
#include <fmt/format.h>

#include <algorithm>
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

fl::Engine* import(std::string_view text, FuzzyFormat format) {
  const std::string s{text};
  if (format == FuzzyFormat::Fll) return fl::FllImporter().fromString(s);
  return fl::FisImporter().fromString(s);
}

// fuzzylite's importers name no line: the first line whose prefix of the text fails the same
// way is it (both importers read section by section and take a section at the end of the
// text as complete, so the prefix fails once it holds the faulty line).
int line_of_failure(const std::vector<std::string_view>& lines, FuzzyFormat format, const std::string& message) {
  if (lines.size() > 4000) return 0;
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

std::string input_header(FuzzyFormat format, const std::string& name) {
  return format == FuzzyFormat::Fll ? "InputVariable: " + name : "Name='" + name + "'";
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
    rules_ += static_cast<int>(engine_->getRuleBlock(i)->numberOfRules());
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
  fl::fuzzylite::setLogging(false);  // a rule that does not load is reported below, not logged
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
      return refuse(line_of(lines, input_header(format, name)),
                    fmt::format("input '{}' is not one nxtloop feeds: {}", name, expected));
    }
  }
  for (const char* name : {"error", "rate"}) {
    if (!engine->hasInputVariable(name)) {
      return refuse(0, fmt::format("no input named '{}': {}", name, expected));
    }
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
      return refuse(format == FuzzyFormat::Fll ? line_of(lines, rule->getText()) : line_of(lines, "[Rules]"),
                    fmt::format("rule '{}': {}", rule->getText(), why));
    }
    if (block->isEnabled()) rules += block->numberOfRules();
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
      return refuse(line_of(lines, input_header(format, v->getName())),
                    fmt::format("input '{}' has the range [{}, {}]: expected a finite range, minimum below maximum",
                                v->getName(), v->getMinimum(), v->getMaximum()));
    }
  }
  out.controller.reset(new FuzzyliteController(std::move(engine)));
  // An output at every point of the ranges: a hole would stop the robot there (0) without
  // the student knowing why.
  FuzzyliteController& c = *out.controller;
  for (int i = 0; i <= 40; ++i) {
    for (int j = 0; j <= 40; ++j) {
      const double e = c.error_min_ + (c.error_max_ - c.error_min_) * i / 40.0;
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
                                     "rules that cover the inputs' ranges, or a number as the output's default",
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
