// SPDX-License-Identifier: GPL-3.0-or-later
// The controller against fuzzylite 6, through the FLL and .fis texts nxtloop exports (on the
// raw inputs: the gains are in the text).
#include <fl/Headers.h>
#include <gtest/gtest.h>

#include <memory>
#include <random>

#include "control/fuzzy_pd.hpp"
#include "control/fuzzy_pd_export.hpp"

namespace nxtloop::control {
namespace {

struct Engine {
  std::unique_ptr<fl::Engine> engine;
  fl::InputVariable* error;
  fl::InputVariable* rate;
  fl::OutputVariable* u;
  explicit Engine(fl::Engine* e)
      : engine(e), error(e->getInputVariable("error")), rate(e->getInputVariable("rate")), u(e->getOutputVariable("u")) {}
  double operator()(double e, double r) {
    error->setValue(e);
    rate->setValue(r);
    engine->process();
    return u->getValue();
  }
};

void expect_matches(Engine& engine, const FuzzyPdParams& p, int points, double range) {
  std::mt19937_64 rng{99};
  std::uniform_real_distribution<double> in{-range * p.L, range * p.L};
  for (int i = 0; i < points; ++i) {
    const double E = in(rng), R = in(rng);
    ASSERT_NEAR(engine(E / p.Ge, R / p.Gr), p.Gu * fuzzy_pd_closed_form(E, R, p.L, p.H), 1e-9 * p.H)
        << "E=" << E << " R=" << R;
  }
  for (double E : {-p.L, 0.0, p.L, 2 * p.L, -2 * p.L}) {
    for (double R : {-p.L, 0.0, p.L, 2 * p.L, -2 * p.L}) {
      ASSERT_NEAR(engine(E / p.Ge, R / p.Gr), p.Gu * fuzzy_pd_closed_form(E, R, p.L, p.H), 1e-9 * p.H)
          << "E=" << E << " R=" << R;
    }
  }
}

TEST(Fuzzylite, TheExportedFllGivesTheSameOutputsOnAHundredThousandPoints) {
  const FuzzyPdParams p{360, 360, 20, 2, 0.5};
  Engine engine{fl::FllImporter().fromString(to_fll(p))};
  std::string status;
  ASSERT_TRUE(engine.engine->isReady(&status)) << status;
  expect_matches(engine, p, 100000, 3.0);
}

TEST(Fuzzylite, HDifferentFromL) {
  const FuzzyPdParams p{100, 37.5, 1, 1, 1};
  Engine engine{fl::FllImporter().fromString(to_fll(p))};
  expect_matches(engine, p, 20000, 3.0);
}

TEST(Fuzzylite, TheExportedFisGivesTheSameOutputs) {
  const FuzzyPdParams p{360, 360, 4.7, 0.025, 1.01};
  Engine engine{fl::FisImporter().fromString(to_fis(p))};
  std::string status;
  ASSERT_TRUE(engine.engine->isReady(&status)) << status;
  expect_matches(engine, p, 20000, 3.0);
}

}  // namespace
}  // namespace nxtloop::control
