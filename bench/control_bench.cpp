// SPDX-License-Identifier: GPL-3.0-or-later
// The fuzzy PD: closed form, rule evaluation and a fuzzylite 6 engine of the same
// controller, over one batch of 10^6 random inputs; and an odometry update.
#include <benchmark/benchmark.h>
#include <fl/Headers.h>

#include <memory>
#include <random>
#include <vector>

#include "control/fuzzy_pd.hpp"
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
  auto* E = engine->getInputVariable("E");
  auto* R = engine->getInputVariable("R");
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
