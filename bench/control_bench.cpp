// SPDX-License-Identifier: GPL-3.0-or-later
// The fuzzy PD: closed form, rule evaluation and a fuzzylite 6 engine of the same
// controller, over one batch of 10^6 random inputs; each kind of controller as the loop
// calls it (--controller); and an odometry update.
#include <benchmark/benchmark.h>
#include <fl/Headers.h>

#include <fstream>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <random>
#include <vector>

#include "control/controller.hpp"
#include "control/fuzzy_pd.hpp"
#include "control/fuzzylite_controller.hpp"
#include "control/fuzzy_pd_export.hpp"
#include "control/odometry.hpp"

namespace nxtloop::control {
namespace {

constexpr double kL = 360.0;

const std::vector<double>& inputs() {
  static const std::vector<double> v = [] {
    std::vector<double> out(2'000'000);  // 10^6 (E, R) pairs
    std::mt19937_64 rng{1};
    std::uniform_real_distribution<double> d{-2 * kL, 2 * kL};
    for (auto& x : out) x = d(rng);
    return out;
  }();
  return v;
}

template <double (*F)(double, double, double, double)>
void run_batch(benchmark::State& state) {
  const auto& in = inputs();
  // The parameters come from a configuration at run time, not from constants the compiler
  // can fold into the comparisons.
  double L = kL, H = kL;
  benchmark::DoNotOptimize(L);
  benchmark::DoNotOptimize(H);
  for (auto _ : state) {
    double sum = 0;
    for (std::size_t i = 0; i < in.size(); i += 2) sum += F(in[i], in[i + 1], L, H);
    benchmark::DoNotOptimize(sum);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(in.size() / 2));
  state.SetLabel("items = evaluations; batch of 10^6");
}

void BM_FuzzyPdClosedForm(benchmark::State& state) { run_batch<fuzzy_pd_closed_form>(state); }
void BM_FuzzyPdRules(benchmark::State& state) { run_batch<fuzzy_pd_rules>(state); }
BENCHMARK(BM_FuzzyPdClosedForm)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FuzzyPdRules)->Unit(benchmark::kMillisecond);

void BM_FuzzyliteEngine(benchmark::State& state) {
  std::unique_ptr<fl::Engine> engine{fl::FllImporter().fromString(to_fll({kL, kL, 1, 1, 1}))};
  auto* E = engine->getInputVariable("error");  // with gains 1, the raw inputs are E and R
  auto* R = engine->getInputVariable("rate");
  auto* u = engine->getOutputVariable("u");
  const auto& in = inputs();
  for (auto _ : state) {
    double sum = 0;
    for (std::size_t i = 0; i < in.size(); i += 2) {
      E->setValue(in[i]);
      R->setValue(in[i + 1]);
      engine->process();
      sum += u->getValue();
    }
    benchmark::DoNotOptimize(sum);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(in.size() / 2));
  state.SetLabel("items = evaluations; batch of 10^6");
}
BENCHMARK(BM_FuzzyliteEngine)->Unit(benchmark::kMillisecond);

// Each kind of controller as the loop calls it (control::AnyController, one virtual call),
// on inputs the loop feeds: error in [-180, 180] degrees, rate in [-720, 720] degrees a
// second. A 100 Hz loop has 10 ms a cycle.
const std::vector<double>& loop_inputs() {
  static const std::vector<double> v = [] {
    std::vector<double> out(200'000);  // 10^5 (error, rate) pairs
    std::mt19937_64 rng{2};
    std::uniform_real_distribution<double> e{-180, 180}, r{-720, 720};
    for (std::size_t i = 0; i < out.size(); i += 2) out[i] = e(rng), out[i + 1] = r(rng);
    return out;
  }();
  return v;
}

void run_controller(benchmark::State& state, AnyController c) {
  const auto& in = loop_inputs();
  for (auto _ : state) {
    double sum = 0;
    for (std::size_t i = 0; i < in.size(); i += 2) sum += c(in[i], in[i + 1]);
    benchmark::DoNotOptimize(sum);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(in.size() / 2));
  state.SetLabel("items = cycles' evaluations; batch of 10^5");
}

AnyController from_file(const std::string& name, const std::string& edit_from = "", const std::string& edit_to = "") {
  std::ifstream in{std::string{NXTLOOP_EXAMPLES_DIR "/controllers/"} + name};
  std::stringstream text;
  text << in.rdbuf();
  std::string t = text.str();
  if (!edit_from.empty()) t.replace(t.find(edit_from), edit_from.size(), edit_to);
  auto load = FuzzyliteController::load(t, name.ends_with(".fis") ? FuzzyFormat::Fis : FuzzyFormat::Fll);
  if (!load.controller) throw std::runtime_error(name + ": " + load.error);
  return AnyController{std::move(load.controller)};
}

void BM_LoopFuzzyPd(benchmark::State& s) { run_controller(s, AnyController{FuzzyPdParams{kL, kL, 20, 0.3, 0.3}}); }
void BM_LoopPid(benchmark::State& s) {
  run_controller(s, AnyController{std::make_unique<PidController>(PidParams{1.5, 0.0, 0.0225, -100, 100})});
}
void BM_LoopFllExportedFuzzyPd(benchmark::State& s) { run_controller(s, from_file("fuzzy-pd-orientation.fll")); }
void BM_LoopFisExportedFuzzyPd(benchmark::State& s) { run_controller(s, from_file("fuzzy-pd-orientation.fis")); }
void BM_LoopFllNineRules(benchmark::State& s) { run_controller(s, from_file("pd9.fll")); }
// The same nine rules as Mamdani with triangles and a centroid over 100 points: what a
// student who draws output sets rather than constants pays.
void BM_LoopFllNineRulesMamdani(benchmark::State& s) {
  std::ifstream in{NXTLOOP_EXAMPLES_DIR "/controllers/pd9.fll"};
  std::stringstream text;
  text << in.rdbuf();
  std::string t = text.str();
  auto edit = [&](const std::string& a, const std::string& b) { t.replace(t.find(a), a.size(), b); };
  edit("aggregation: none", "aggregation: Maximum");
  edit("defuzzifier: WeightedAverage TakagiSugeno", "defuzzifier: Centroid 100");
  edit("implication: none", "implication: Minimum");
  edit("big_negative Constant -100", "big_negative Triangle -130 -100 -70");
  edit("negative Constant -30", "negative Triangle -60 -30 0");
  edit("zero Constant 0", "zero Triangle -30 0 30");
  edit("positive Constant 30", "positive Triangle 0 30 60");
  edit("big_positive Constant 100", "big_positive Triangle 70 100 130");
  auto load = FuzzyliteController::load(t, FuzzyFormat::Fll);
  if (!load.controller) throw std::runtime_error("mamdani: " + load.error);
  run_controller(s, AnyController{std::move(load.controller)});
}
BENCHMARK(BM_LoopFuzzyPd);
BENCHMARK(BM_LoopPid);
BENCHMARK(BM_LoopFllExportedFuzzyPd);
BENCHMARK(BM_LoopFisExportedFuzzyPd);
BENCHMARK(BM_LoopFllNineRules);
BENCHMARK(BM_LoopFllNineRulesMamdani);

void odometry_update(benchmark::State& state, OdometryIntegration integration) {
  Odometry odo{RobotGeometry{}, integration};
  double l = 3, r = 5;
  for (auto _ : state) {
    odo.update(l, r);
    benchmark::DoNotOptimize(odo.pose());
    l = -l;  // keep the pose bounded and the branch honest
  }
  state.SetItemsProcessed(state.iterations());
}
void BM_OdometryUpdate(benchmark::State& s) { odometry_update(s, OdometryIntegration::Midpoint); }
void BM_OdometryUpdateExactArc(benchmark::State& s) { odometry_update(s, OdometryIntegration::ExactArc); }
BENCHMARK(BM_OdometryUpdate);
BENCHMARK(BM_OdometryUpdateExactArc);

}  // namespace
}  // namespace nxtloop::control
