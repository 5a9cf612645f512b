// SPDX-License-Identifier: GPL-3.0-or-later
#include "control/fuzzy_pd_export.hpp"

#include <fmt/format.h>

namespace nxtloop::control {

std::string to_fll(const FuzzyPdParams& p) {
  return fmt::format(
      "# nxtloop fuzzy PD (Ge = {Ge:.17g}, Gr = {Gr:.17g}, Gu = {Gu:.17g} are applied outside the engine)\n"
      "Engine: FuzzyPD\n"
      "InputVariable: E\n"
      "  enabled: true\n"
      "  range: {nL:.17g} {L:.17g}\n"
      "  lock-range: false\n"
      "  term: negative Ramp {L:.17g} {nL:.17g}\n"
      "  term: positive Ramp {nL:.17g} {L:.17g}\n"
      "InputVariable: R\n"
      "  enabled: true\n"
      "  range: {nL:.17g} {L:.17g}\n"
      "  lock-range: false\n"
      "  term: negative Ramp {L:.17g} {nL:.17g}\n"
      "  term: positive Ramp {nL:.17g} {L:.17g}\n"
      "OutputVariable: u\n"
      "  enabled: true\n"
      "  range: {nH:.17g} {H:.17g}\n"
      "  lock-range: false\n"
      "  aggregation: none\n"
      "  defuzzifier: WeightedAverage TakagiSugeno\n"
      "  default: nan\n"
      "  lock-previous: false\n"
      "  term: negative Constant {nH:.17g}\n"
      "  term: zero Constant 0\n"
      "  term: positive Constant {H:.17g}\n"
      "RuleBlock: rules\n"
      "  enabled: true\n"
      "  conjunction: Minimum\n"
      "  disjunction: none\n"
      "  implication: none\n"
      "  activation: General\n"
      "  rule: if E is positive and R is positive then u is positive\n"
      "  rule: if E is positive and R is negative then u is zero\n"
      "  rule: if E is negative and R is positive then u is zero\n"
      "  rule: if E is negative and R is negative then u is negative\n",
      fmt::arg("Ge", p.Ge), fmt::arg("Gr", p.Gr), fmt::arg("Gu", p.Gu), fmt::arg("L", p.L),
      fmt::arg("nL", -p.L), fmt::arg("H", p.H), fmt::arg("nH", -p.H));
}

std::string to_fis(const FuzzyPdParams& p) {
  const double far = kFisShoulder * p.L;
  std::string inputs;
  for (int i = 1; i <= 2; ++i) {
    inputs += fmt::format(
        "[Input{i}]\n"
        "Name='{name}'\n"
        "Range=[{nL:.17g} {L:.17g}]\n"
        "NumMFs=2\n"
        "MF1='negative':'trapmf',[{nfar:.17g} {nfar1:.17g} {nL:.17g} {L:.17g}]\n"
        "MF2='positive':'trapmf',[{nL:.17g} {L:.17g} {far1:.17g} {far:.17g}]\n\n",
        fmt::arg("i", i), fmt::arg("name", i == 1 ? "E" : "R"), fmt::arg("L", p.L), fmt::arg("nL", -p.L),
        fmt::arg("far", far), fmt::arg("far1", far - p.L), fmt::arg("nfar", -far), fmt::arg("nfar1", -far + p.L));
  }
  return fmt::format(
      "% nxtloop fuzzy PD (Ge = {Ge:.17g}, Gr = {Gr:.17g}, Gu = {Gu:.17g} are applied outside the FIS)\n"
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
      "Range=[{nH:.17g} {H:.17g}]\n"
      "NumMFs=3\n"
      "MF1='negative':'constant',[{nH:.17g}]\n"
      "MF2='zero':'constant',[0]\n"
      "MF3='positive':'constant',[{H:.17g}]\n\n"
      "[Rules]\n"
      "2 2, 3 (1) : 1\n"
      "2 1, 2 (1) : 1\n"
      "1 2, 2 (1) : 1\n"
      "1 1, 1 (1) : 1\n",
      fmt::arg("Ge", p.Ge), fmt::arg("Gr", p.Gr), fmt::arg("Gu", p.Gu), fmt::arg("inputs", inputs),
      fmt::arg("H", p.H), fmt::arg("nH", -p.H));
}

}  // namespace nxtloop::control
