// SPDX-License-Identifier: GPL-3.0-or-later
// Odometry against analytic straight lines, spins and arcs; heading frames and fusion.
#include <gtest/gtest.h>

#include <random>

#include "control/odometry.hpp"

namespace nxtloop::control {
namespace {

const RobotGeometry kGeometry{0.094, 2 * kPi * 0.028, 360};

TEST(Odometry, AStraightLineCoversThePerimeterPerTurn) {
  for (auto integration : {OdometryIntegration::Midpoint, OdometryIntegration::ExactArc}) {
    Odometry odo{kGeometry, integration, Pose{0, 0, deg_to_rad(30)}};
    for (int i = 0; i < 100; ++i) odo.update(36, 36);  // ten turns
    EXPECT_NEAR(odo.pose().x_m, 10 * kGeometry.wheel_perimeter_m * std::cos(deg_to_rad(30)), 1e-12);
    EXPECT_NEAR(odo.pose().y_m, 10 * kGeometry.wheel_perimeter_m * std::sin(deg_to_rad(30)), 1e-12);
    EXPECT_NEAR(odo.pose().theta_rad, deg_to_rad(30), 1e-15);
  }
}

TEST(Odometry, ASpinInPlaceTurnsByTheWheelPathOverB) {
  Odometry odo{kGeometry};
  for (int i = 0; i < 50; ++i) odo.update(-10, 10);
  const double arc = 500 * kGeometry.wheel_perimeter_m / 360;
  EXPECT_NEAR(odo.pose().theta_rad, 2 * arc / kGeometry.wheel_separation_m, 1e-12);
  EXPECT_NEAR(odo.pose().x_m, 0, 1e-15);
  EXPECT_NEAR(odo.pose().y_m, 0, 1e-15);
}

TEST(Odometry, AnArcEndsOnTheCircle) {
  // Left wheel on radius r - b/2, right on r + b/2: a circle of radius r about (0, r).
  const double r = 0.5, b = kGeometry.wheel_separation_m;
  const double per_tick = kGeometry.wheel_perimeter_m / 360;
  const double quarter = kPi / 2;
  const int steps = 400;
  const double dl = (r - b / 2) * quarter / steps / per_tick, dr = (r + b / 2) * quarter / steps / per_tick;
  Odometry exact{kGeometry, OdometryIntegration::ExactArc}, mid{kGeometry, OdometryIntegration::Midpoint};
  for (int i = 0; i < steps; ++i) {
    exact.update(dl, dr);
    mid.update(dl, dr);
  }
  EXPECT_NEAR(exact.pose().x_m, r, 1e-12);
  EXPECT_NEAR(exact.pose().y_m, r, 1e-12);
  EXPECT_NEAR(exact.pose().theta_rad, quarter, 1e-12);
  EXPECT_NEAR(mid.pose().x_m, r, 1e-6);  // second order in the step
  EXPECT_NEAR(mid.pose().y_m, r, 1e-6);
}

TEST(Odometry, CumulativeCountsAreTurnedIntoIncrements) {
  Odometry odo{kGeometry};
  odo.update_from_counts(1000, 1000);  // the first only records
  EXPECT_EQ(odo.pose().x_m, 0.0);
  odo.update_from_counts(1360, 1360);
  odo.update_from_counts(1720, 1720);
  EXPECT_NEAR(odo.pose().x_m, 2 * kGeometry.wheel_perimeter_m, 1e-12);  // not 1000 + ... (C6)
}

TEST(Heading, WrapsIntoHalfOpenIntervals) {
  EXPECT_EQ(wrap180(180), 180);
  EXPECT_EQ(wrap180(-180), 180);
  EXPECT_EQ(wrap180(190), -170);
  EXPECT_EQ(wrap180(-190), 170);
  EXPECT_EQ(wrap180(720 + 45), 45);
  EXPECT_EQ(wrap360(-1), 359);
  EXPECT_EQ(wrap360(360), 0);
  EXPECT_NEAR(wrap_pi(3 * kPi), kPi, 1e-12);
}

TEST(Heading, TheCompassTurnsTheOtherWayFromTheOdometry) {
  const CompassFrame f{90.0, 0.0};  // heading 90 at theta 0
  EXPECT_NEAR(f.to_theta(90), 0.0, 1e-15);
  EXPECT_NEAR(f.to_theta(80), deg_to_rad(10), 1e-12);   // compass down: counter-clockwise
  EXPECT_NEAR(f.to_theta(100), deg_to_rad(-10), 1e-12);
  EXPECT_NEAR(f.to_heading(deg_to_rad(10)), 80, 1e-12);
  EXPECT_NEAR(f.to_heading(f.to_theta(271)), 271, 1e-9);
}

TEST(Heading, RatesPerSampleAndPerSecond) {
  EXPECT_EQ(error_rate(10, 4, RateUnit::PerSample, 0.1), 6);
  EXPECT_DOUBLE_EQ(error_rate(10, 4, RateUnit::PerSecond, 0.1), 60);
  EXPECT_EQ(error_rate(-175, 175, RateUnit::PerSample, 0.1), 10);  // across the wrap
  EXPECT_DOUBLE_EQ(rate_gain_per_second(2.0, 0.01), 0.02);
}

TEST(HeadingFusion, FollowsTheOdometryAndIsPulledToTheCompass) {
  HeadingFusion fusion{0.05};
  EXPECT_EQ(fusion.update(0.0, 0.5), 0.5);  // starts from the compass
  double fused = 0.5;
  for (int i = 0; i < 200; ++i) fused = fusion.update(0.01 * (i + 1), 0.5 + 0.01 * (i + 1));
  EXPECT_NEAR(fused, 0.5 + 2.0, 1e-9);  // odometry drifted by 0.5, the compass kept it right
  HeadingFusion noisy{0.05};
  std::mt19937_64 rng{3};
  std::normal_distribution<double> noise{0.0, deg_to_rad(0.5)};
  double sq = 0;
  noisy.update(0, 0);
  for (int i = 0; i < 5000; ++i) {
    const double f = noisy.update(0, noise(rng));
    sq += f * f;
  }
  EXPECT_LT(std::sqrt(sq / 5000), deg_to_rad(0.5) / 3);  // noise damped
}

}  // namespace
}  // namespace nxtloop::control
