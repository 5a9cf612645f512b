// SPDX-License-Identifier: GPL-3.0-or-later
// The gains' ranges (control/gain_limits.hpp, control/README.md section 7): each range's edges
// in and out, for both laws; NaN, the infinities, subnormals, huge and negative values out;
// every experiment's default gains in; each refusal names the gain, its value and its range.
#include "control/gain_limits.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace nxtloop::control {
namespace {

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
// Values no range holds: not a number, infinite, subnormal, huge, negative.
const std::vector<double> kNever{kNan, kInf, -kInf, 5e-324, std::numeric_limits<double>::denorm_min(), 1e308,
                                 -1e308, -1, -1e-6};

// Edges: in at each end, out just past each.
void expect_range(const GainRange& r, double lo, double hi, bool zero) {
  EXPECT_TRUE(r.holds(lo));
  EXPECT_TRUE(r.holds(hi));
  EXPECT_FALSE(r.holds(std::nextafter(lo, 0.0)));
  EXPECT_FALSE(r.holds(std::nextafter(hi, kInf)));
  EXPECT_EQ(r.holds(0.0), zero);
  EXPECT_EQ(r.holds(-0.0), zero);
  for (double v : kNever) EXPECT_FALSE(r.holds(v)) << v;
}

TEST(GainLimits, TheRangesAndTheirEdges) {
  expect_range(FuzzyGainRanges::kGe, 0.01, 1000, false);
  expect_range(FuzzyGainRanges::gr(RateUnit::PerSample), 1e-6, 1000, true);
  expect_range(FuzzyGainRanges::gr(RateUnit::PerSecond), 1e-6, 10, true);
  expect_range(FuzzyGainRanges::kGu, 0.001, 100, false);
  expect_range(PidGainRanges::kGain, 1e-6, 1000, true);
}

TEST(GainLimits, TheExperimentsDefaultsAreInside) {
  // orientation and path, paper's law (per sample) and compensated (per second).
  EXPECT_EQ(check_fuzzy_gains(RateUnit::PerSample, 20, 2, 0.5), std::nullopt);
  EXPECT_EQ(check_fuzzy_gains(RateUnit::PerSecond, 20, 0.3, 0.3), std::nullopt);
  EXPECT_EQ(check_fuzzy_gains(RateUnit::PerSample, 4.7, 0.025, 1.01), std::nullopt);
  EXPECT_EQ(check_fuzzy_gains(RateUnit::PerSecond, 4.7, 0.00025, 1.01), std::nullopt);
  // The PID's default: the fuzzy PD's linear equivalent (KP = Gu H Ge / 4L, KD = Gu H Gr / 4L).
  EXPECT_EQ(check_pid_gains(1.5, 0, 0.0225), std::nullopt);
  EXPECT_EQ(check_pid_gains(0.3 * 360 * 20 / 1440, 0, 1.01 * 360 * 0.00025 / 1440), std::nullopt);
  EXPECT_EQ(check_pid_gains(0, 0, 0), std::nullopt);
}

TEST(GainLimits, EachFuzzyGainOutsideItsRangeIsRefusedByName) {
  for (const auto unit : {RateUnit::PerSample, RateUnit::PerSecond}) {
    SCOPED_TRACE(unit == RateUnit::PerSample ? "per sample" : "per second");
    const double gr_hi = unit == RateUnit::PerSample ? 1000 : 10;
    EXPECT_EQ(check_fuzzy_gains(unit, 0.01, 0, 0.001), std::nullopt);
    EXPECT_EQ(check_fuzzy_gains(unit, 1000, gr_hi, 100), std::nullopt);
    EXPECT_EQ(check_fuzzy_gains(unit, 1, 1e-6, 1), std::nullopt);
    for (double v : kNever) {
      SCOPED_TRACE(v);
      const auto ge = check_fuzzy_gains(unit, v, 1, 1);
      ASSERT_TRUE(ge);
      EXPECT_EQ(ge->rfind("Ge = ", 0), 0u) << *ge;
      EXPECT_NE(ge->find("expected 0.01 to 1000"), std::string::npos) << *ge;
      const auto gr = check_fuzzy_gains(unit, 1, v, 1);
      ASSERT_TRUE(gr);
      EXPECT_EQ(gr->rfind("Gr = ", 0), 0u) << *gr;
      const auto gu = check_fuzzy_gains(unit, 1, 1, v);
      ASSERT_TRUE(gu);
      EXPECT_EQ(gu->rfind("Gu = ", 0), 0u) << *gu;
      EXPECT_NE(gu->find("expected 0.001 to 100"), std::string::npos) << *gu;
    }
    EXPECT_TRUE(check_fuzzy_gains(unit, 0, 1, 1));  // no error gain, no control
    EXPECT_TRUE(check_fuzzy_gains(unit, 1, 1, 0));
    EXPECT_TRUE(check_fuzzy_gains(unit, 1, std::nextafter(gr_hi, kInf), 1));
    EXPECT_TRUE(check_fuzzy_gains(unit, 1, 9e-7, 1));
  }
  // The rate's range is the law's: 50 per sample is the paper's kind of gain, not per second.
  EXPECT_EQ(check_fuzzy_gains(RateUnit::PerSample, 20, 50, 0.5), std::nullopt);
  EXPECT_EQ(check_fuzzy_gains(RateUnit::PerSecond, 20, 50, 0.5),
            "Gr = 50 is outside its range: expected 0, or 1e-06 to 10 (per degree a second, the compensated law)");
  EXPECT_EQ(check_fuzzy_gains(RateUnit::PerSample, 20, 2000, 0.5),
            "Gr = 2000 is outside its range: expected 0, or 1e-06 to 1000 (per degree a sample, the paper's law)");
  EXPECT_EQ(check_fuzzy_gains(RateUnit::PerSecond, 1e308, 0.3, 0.3),
            "Ge = 1e+308 is outside its range: expected 0.01 to 1000");
}

TEST(GainLimits, EachPidGainOutsideItsRangeIsRefusedByName) {
  EXPECT_EQ(check_pid_gains(1e-6, 1e-6, 1e-6), std::nullopt);
  EXPECT_EQ(check_pid_gains(1000, 1000, 1000), std::nullopt);
  for (double v : kNever) {
    SCOPED_TRACE(v);
    for (int i = 0; i < 3; ++i) {
      double g[3] = {1, 0, 0.02};
      g[i] = v;
      const auto why = check_pid_gains(g[0], g[1], g[2]);
      ASSERT_TRUE(why);
      const char* names[] = {"KP = ", "KI = ", "KD = "};
      EXPECT_EQ(why->rfind(names[i], 0), 0u) << *why;
      EXPECT_NE(why->find("expected 0, or 1e-06 to 1000"), std::string::npos) << *why;
    }
  }
  EXPECT_EQ(check_pid_gains(1e308, 1e308, 1e308), "KP = 1e+308 is outside its range: expected 0, or 1e-06 to 1000");
  EXPECT_EQ(check_pid_gains(1e6, 0, 5e-324), "KP = 1000000 is outside its range: expected 0, or 1e-06 to 1000");
  EXPECT_EQ(check_pid_gains(1, 0, 5e-324), "KD = 5e-324 is outside its range: expected 0, or 1e-06 to 1000");
  EXPECT_TRUE(check_pid_gains(std::nextafter(1000.0, kInf), 0, 0));
  EXPECT_TRUE(check_pid_gains(0, std::nextafter(1e-6, 0.0), 0));
}

}  // namespace
}  // namespace nxtloop::control
