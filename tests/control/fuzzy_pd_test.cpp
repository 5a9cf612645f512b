// SPDX-License-Identifier: GPL-3.0-or-later
// The closed form against the rule evaluation, and the controller's properties.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "control/fuzzy_pd.hpp"

namespace nxtloop::control {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

void expect_agree(double E, double R, double L, double H) {
  const double c = fuzzy_pd_closed_form(E, R, L, H);
  const double r = fuzzy_pd_rules(E, R, L, H);
  ASSERT_NEAR(c, r, 1e-12 * H) << "E=" << E << " R=" << R << " L=" << L;
  ASSERT_NEAR(c, fuzzy_pd_by_region(E, R, L, H), 1e-12 * H) << "E=" << E << " R=" << R << " L=" << L;
}

TEST(FuzzyPd, ClosedFormEqualsTheRulesOnAMillionRandomPoints) {
  std::mt19937_64 rng{2024};
  std::uniform_real_distribution<double> scale{0.5, 500.0};
  for (int i = 0; i < 1'000'000; ++i) {
    const double L = i % 1000 == 0 ? scale(rng) : 360.0;
    const double H = i % 3 == 0 ? L : 0.5 * L + (i % 7);
    std::uniform_real_distribution<double> in{-3 * L, 3 * L};
    expect_agree(in(rng), in(rng), L, H);
  }
}

TEST(FuzzyPd, ClosedFormEqualsTheRulesOnEveryBoundaryAndDiagonal) {
  const double L = 360, H = 360;
  std::mt19937_64 rng{7};
  std::uniform_real_distribution<double> t{-4 * L, 4 * L};
  const double edges[] = {-L, 0.0, L, -2 * L, 2 * L, std::nextafter(L, 0.0), std::nextafter(L, 2 * L),
                          std::nextafter(-L, 0.0), std::nextafter(-L, -2 * L), -0.0};
  for (double edge : edges) {
    for (int i = 0; i < 2000; ++i) {
      const double other = t(rng);
      expect_agree(edge, other, L, H);
      expect_agree(other, edge, L, H);
    }
    for (double edge2 : edges) expect_agree(edge, edge2, L, H);
  }
  for (int i = 0; i < 20000; ++i) {
    const double a = t(rng);
    expect_agree(a, a, L, H);    // |E| = |R|
    expect_agree(a, -a, L, H);
    expect_agree(-a, a, L, H);
  }
}

TEST(FuzzyPd, InfinitiesSaturate) {
  const double L = 360, H = 100;
  for (double other : {-1e300, -L, -1.0, 0.0, 1.0, L, 1e300, kInf, -kInf}) {
    expect_agree(kInf, other, L, H);
    expect_agree(-kInf, other, L, H);
    expect_agree(other, kInf, L, H);
    expect_agree(other, -kInf, L, H);
  }
  EXPECT_EQ(fuzzy_pd_closed_form(kInf, kInf, L, H), H);
  EXPECT_EQ(fuzzy_pd_closed_form(-kInf, -kInf, L, H), -H);
  EXPECT_EQ(fuzzy_pd_closed_form(kInf, -kInf, L, H), 0.0);
  EXPECT_EQ(fuzzy_pd_closed_form(kInf, 0.0, L, H), H / 2);
}

TEST(FuzzyPd, NanInGivesNanOut) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(std::isnan(fuzzy_pd_closed_form(nan, 1.0, 360, 360)));
  EXPECT_TRUE(std::isnan(fuzzy_pd_closed_form(1.0, nan, 360, 360)));
  EXPECT_TRUE(std::isnan(fuzzy_pd_rules(nan, kInf, 360, 360)));
  EXPECT_TRUE(std::isnan(fuzzy_pd_closed_form(nan, kInf, 360, 360)));
  EXPECT_TRUE(std::isnan(fuzzy_pd_closed_form(-kInf, nan, 360, 360)));
  EXPECT_TRUE(std::isnan(fuzzy_pd_by_region(nan, 0.0, 360, 360)));
  EXPECT_TRUE(std::isnan(FuzzyPd{}(nan, 0.0)));
}

TEST(FuzzyPd, MatchesThePapersEquationSixWithHEqualL) {
  const double L = 360;
  // IC1-IC8: H(E+R)/(2(2L - max(|E|,|R|))).
  EXPECT_DOUBLE_EQ(fuzzy_pd_closed_form(180, 90, L, L), L * 270 / (2 * (720 - 180)));
  EXPECT_DOUBLE_EQ(fuzzy_pd_closed_form(90, -180, L, L), L * -90 / (2 * (720 - 180)));
  // Strips and corners.
  EXPECT_DOUBLE_EQ(fuzzy_pd_closed_form(400, 100, L, L), L * (L + 100) / (2 * L));
  EXPECT_DOUBLE_EQ(fuzzy_pd_closed_form(-100, -400, L, L), L * (-100 - L) / (2 * L));
  EXPECT_DOUBLE_EQ(fuzzy_pd_closed_form(400, 400, L, L), L);
  EXPECT_DOUBLE_EQ(fuzzy_pd_closed_form(-400, 400, L, L), 0.0);
  EXPECT_DOUBLE_EQ(fuzzy_pd_closed_form(0, 0, L, L), 0.0);
}

TEST(FuzzyPd, IsOdd) {
  std::mt19937_64 rng{11};
  std::uniform_real_distribution<double> in{-1000, 1000};
  for (int i = 0; i < 100000; ++i) {
    const double E = in(rng), R = in(rng);
    EXPECT_EQ(fuzzy_pd_closed_form(-E, -R, 360, 360), -fuzzy_pd_closed_form(E, R, 360, 360));
  }
}

TEST(FuzzyPd, IsMonotoneInEachInput) {
  std::mt19937_64 rng{13};
  std::uniform_real_distribution<double> in{-1000, 1000}, step{0, 50};
  for (int i = 0; i < 100000; ++i) {
    const double E = in(rng), R = in(rng), d = step(rng);
    EXPECT_LE(fuzzy_pd_closed_form(E, R, 360, 360), fuzzy_pd_closed_form(E + d, R, 360, 360) + 1e-12);
    EXPECT_LE(fuzzy_pd_closed_form(E, R, 360, 360), fuzzy_pd_closed_form(E, R + d, 360, 360) + 1e-12);
  }
}

TEST(FuzzyPd, IsContinuousAcrossEveryRegionBoundary) {
  const double L = 360, H = 360, eps = 1e-9;
  std::mt19937_64 rng{17};
  std::uniform_real_distribution<double> in{-3 * L, 3 * L};
  for (int i = 0; i < 20000; ++i) {
    const double t = in(rng);
    for (auto [E, R] : {std::pair{L, t}, std::pair{-L, t}, std::pair{t, L}, std::pair{t, -L}, std::pair{t, t},
                        std::pair{t, -t}, std::pair{0.0, t}, std::pair{t, 0.0}}) {
      for (auto [dE, dR] : {std::pair{eps, 0.0}, std::pair{-eps, 0.0}, std::pair{0.0, eps}, std::pair{0.0, -eps}}) {
        EXPECT_NEAR(fuzzy_pd_closed_form(E + dE, R + dR, L, H), fuzzy_pd_closed_form(E, R, L, H), 1e-8 * H);
      }
    }
  }
}

TEST(FuzzyPd, TheControllerAppliesTheGains) {
  FuzzyPd fpd{{360, 360, 20, 2, 0.5}};
  EXPECT_DOUBLE_EQ(fpd(90, 0), 0.5 * fuzzy_pd_closed_form(1800, 0, 360, 360));
  EXPECT_DOUBLE_EQ(fpd(90, 0), 90.0);
  FuzzyPd rules{{360, 360, 20, 2, 0.5}, FuzzyPdMethod::Rules};
  EXPECT_NEAR(rules(3.3, -1.2), fpd(3.3, -1.2), 1e-12 * 360);
}

TEST(FuzzyPd, ParametersAreChecked) {
  EXPECT_EQ(FuzzyPdParams{}.invalid(), nullptr);
  EXPECT_NE((FuzzyPdParams{0, 1, 1, 1, 1}.invalid()), nullptr);
  EXPECT_NE((FuzzyPdParams{1, -1, 1, 1, 1}.invalid()), nullptr);
  EXPECT_NE((FuzzyPdParams{1, 1, kInf, 1, 1}.invalid()), nullptr);
}

}  // namespace
}  // namespace nxtloop::control
