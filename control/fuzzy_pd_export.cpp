// SPDX-License-Identifier: GPL-3.0-or-later
#include "control/fuzzy_pd_export.hpp"

#include <fmt/format.h>

namespace nxtloop::control {

const char* unexportable(const FuzzyPdParams& p) {
  if (const char* why = p.invalid()) return why;
  if (!(p.Ge > 0) || !(p.Gr > 0)) {
    return "Ge and Gr must be positive to be written (the ramps are on the raw inputs, at +-L/Ge and +-L/Gr)";
  }
  return nullptr;
}

std::string to_fll(const FuzzyPdParams& p) {
  const double le = p.L / p.Ge, lr = p.L / p.Gr, h = p.Gu * p.H;
  return fmt::format(
      "# nxtloop fuzzy PD: u = Gu FPD(Ge error, Gr rate) with L = {L:.17g}, H = {H:.17g}, Ge = {Ge:.17g},\n"
      "# Gr = {Gr:.17g}, Gu = {Gu:.17g} (control/README.md section 1), on the raw inputs the loop feeds.\n"
      "Engine: FuzzyPD\n"
      "InputVariable: error\n"
      "  enabled: true\n"
      "  range: {nle:.17g} {le:.17g}\n"
      "  lock-range: false\n"
      "  term: negative Ramp {le:.17g} {nle:.17g}\n"
      "  term: positive Ramp {nle:.17g} {le:.17g}\n"
      "InputVariable: rate\n"
      "  enabled: true\n"
      "  range: {nlr:.17g} {lr:.17g}\n"
      "  lock-range: false\n"
      "  term: negative Ramp {lr:.17g} {nlr:.17g}\n"
      "  term: positive Ramp {nlr:.17g} {lr:.17g}\n"
      "OutputVariable: u\n"
      "  enabled: true\n"
      "  range: {nh:.17g} {h:.17g}\n"
      "  lock-range: false\n"
      "  aggregation: none\n"
      "  defuzzifier: WeightedAverage TakagiSugeno\n"
      "  default: nan\n"
      "  lock-previous: false\n"
      "  term: negative Constant {nh:.17g}\n"
      "  term: zero Constant 0\n"
      "  term: positive Constant {h:.17g}\n"
      "RuleBlock: rules\n"
      "  enabled: true\n"
      "  conjunction: Minimum\n"
      "  disjunction: none\n"
      "  implication: none\n"
      "  activation: General\n"
      "  rule: if error is positive and rate is positive then u is positive\n"
      "  rule: if error is positive and rate is negative then u is zero\n"
      "  rule: if error is negative and rate is positive then u is zero\n"
      "  rule: if error is negative and rate is negative then u is negative\n",
      fmt::arg("Ge", p.Ge), fmt::arg("Gr", p.Gr), fmt::arg("Gu", p.Gu), fmt::arg("L", p.L), fmt::arg("H", p.H),
      fmt::arg("le", le), fmt::arg("nle", -le), fmt::arg("lr", lr), fmt::arg("nlr", -lr), fmt::arg("h", h),
      fmt::arg("nh", -h));
}

std::string to_fis(const FuzzyPdParams& p) {
  std::string inputs;
  for (int i = 1; i <= 2; ++i) {
    const double l = p.L / (i == 1 ? p.Ge : p.Gr), far = kFisShoulder * l;
    inputs += fmt::format(
        "[Input{i}]\n"
        "Name='{name}'\n"
        "Range=[{nl:.17g} {l:.17g}]\n"
        "NumMFs=2\n"
        "MF1='negative':'trapmf',[{nfar:.17g} {nfar1:.17g} {nl:.17g} {l:.17g}]\n"
        "MF2='positive':'trapmf',[{nl:.17g} {l:.17g} {far1:.17g} {far:.17g}]\n\n",
        fmt::arg("i", i), fmt::arg("name", i == 1 ? "error" : "rate"), fmt::arg("l", l), fmt::arg("nl", -l),
        fmt::arg("far", far), fmt::arg("far1", far - l), fmt::arg("nfar", -far), fmt::arg("nfar1", -far + l));
  }
  const double h = p.Gu * p.H;
  return fmt::format(
      "% nxtloop fuzzy PD: u = Gu FPD(Ge error, Gr rate) with L = {L:.17g}, H = {H:.17g}, Ge = {Ge:.17g},\n"
      "% Gr = {Gr:.17g}, Gu = {Gu:.17g} (control/README.md section 1), on the raw inputs the loop feeds.\n"
      "[System]\n"
      "Name='fuzzy_pd'\n"
      "Type='sugeno'\n"
      "Version=2.0\n"
      "NumInputs=2\n"
      "NumOutputs=1\n"
      "NumRules=4\n"
      "AndMethod='min'\n"
      "OrMethod='max'\n"
      "ImpMethod='prod'\n"
      "AggMethod='sum'\n"
      "DefuzzMethod='wtaver'\n\n"
      "{inputs}"
      "[Output1]\n"
      "Name='u'\n"
      "Range=[{nh:.17g} {h:.17g}]\n"
      "NumMFs=3\n"
      "MF1='negative':'constant',[{nh:.17g}]\n"
      "MF2='zero':'constant',[0]\n"
      "MF3='positive':'constant',[{h:.17g}]\n\n"
      "[Rules]\n"
      "2 2, 3 (1) : 1\n"
      "2 1, 2 (1) : 1\n"
      "1 2, 2 (1) : 1\n"
      "1 1, 1 (1) : 1\n",
      fmt::arg("Ge", p.Ge), fmt::arg("Gr", p.Gr), fmt::arg("Gu", p.Gu), fmt::arg("L", p.L), fmt::arg("inputs", inputs),
      fmt::arg("H", p.H), fmt::arg("h", h), fmt::arg("nh", -h));
}

}  // namespace nxtloop::control
