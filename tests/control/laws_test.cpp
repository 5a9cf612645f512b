// SPDX-License-Identifier: GPL-3.0-or-later
// The control laws on simple plants: the orientation law settles from 90 degrees with the
// paper's gains, the path tracker brings a kinematic robot through a square.
#include <gtest/gtest.h>

#include "control/linear_pid.hpp"
#include "control/orientation_law.hpp"
#include "control/path_tracker.hpp"

namespace nxtloop::control {
namespace {

// Turning in place: the heading rate follows the power difference with a first-order lag
// (a motor's), 360 degrees a second per 100 power.
struct TurningPlant {
  double heading = 0.0, rate = 0.0;
  void step(double power_left, double dt) {
    const double target = 3.6 * power_left;
    rate += (target - rate) * (1 - std::exp(-dt / 0.08));
    heading = wrap360(heading + rate * dt);
  }
};

TEST(OrientationLaw, SettlesFromNinetyDegreesWithThePapersGains) {
  OrientationLaw law;  // Ge 20, Gr 2, Gu 0.5, L 360
  law.set_target(90);
  TurningPlant plant;
  double worst_after_settling = 0;
  for (int i = 0; i < 300; ++i) {
    const auto o = law.step(plant.heading);
    EXPECT_EQ(o.power_right, -o.power_left);
    if (i == 0) {
      EXPECT_EQ(o.error_deg, 90);
    }
    if (i > 200) worst_after_settling = std::max(worst_after_settling, std::abs(o.error_deg));
    plant.step(o.power_left, 0.01);
  }
  EXPECT_LT(worst_after_settling, 2.0);
}

TEST(OrientationLaw, TurnsTheShortWayAndTheSameWayForEitherSign) {
  OrientationLaw law;
  law.set_target(350);
  auto o = law.step(10);  // 20 degrees anticlockwise: e < 0
  EXPECT_EQ(o.error_deg, -20);
  EXPECT_LT(o.power_left, 0);  // C4: no double negation
  law.reset();
  law.set_target(30);
  o = law.step(10);
  EXPECT_GT(o.power_left, 0);
  EXPECT_EQ(o.rate, 0.0);  // first sample: r = 0, not r = e
}

TEST(OrientationLaw, TheOutputIsClampedToThePowerRange) {
  OrientationParams p;
  p.fuzzy.Gu = 10;
  OrientationLaw law{p};
  law.set_target(180);
  EXPECT_EQ(law.step(0).u, 100);
}

TEST(OrientationLaw, RunsWithTheLinearPidToo) {
  OrientationLaw<LinearPid> law{OrientationParams{}, LinearPid{PidParams{2.0, 0.0, 4.0}}};
  law.set_target(90);
  TurningPlant plant;
  for (int i = 0; i < 400; ++i) plant.step(law.step(plant.heading).power_left, 0.01);
  EXPECT_NEAR(plant.heading, 90, 2.0);
}

// A kinematic differential-drive robot: wheel speed proportional to power.
struct KinematicRobot {
  Pose pose;
  void step(double power_left, double power_right, double dt) {
    const double full = 17.8;  // rad/s at power 100
    const double vl = power_left / 100 * full * 0.028, vr = power_right / 100 * full * 0.028;
    const double v = (vl + vr) / 2, w = (vr - vl) / 0.094;
    pose.x_m += v * std::cos(pose.theta_rad + w * dt / 2) * dt;
    pose.y_m += v * std::sin(pose.theta_rad + w * dt / 2) * dt;
    pose.theta_rad += w * dt;
  }
};

TEST(PathTracker, DrivesThroughASquareOfWaypoints) {
  PathTracker tracker;  // the paper's gains
  const std::vector<Eigen::Vector2d> square{{1, 0}, {1, 1}, {0, 1}, {0, 0}};
  tracker.set_waypoints(square);
  KinematicRobot robot;
  std::size_t reached = 0;
  double closest[4] = {1e9, 1e9, 1e9, 1e9};
  int steps = 0;
  for (; steps < 20000 && !tracker.finished(); ++steps) {
    const auto o = tracker.step(robot.pose);
    if (o.finished) break;
    reached = std::max(reached, o.waypoint);
    for (int k = 0; k < 4; ++k) {
      closest[k] = std::min(closest[k], (square[k] - Eigen::Vector2d{robot.pose.x_m, robot.pose.y_m}).norm());
    }
    robot.step(o.power_left, o.power_right, 0.01);
  }
  EXPECT_TRUE(tracker.finished()) << "after " << steps << " steps, aiming at " << reached;
  for (double c : closest) EXPECT_LT(c, 0.05);
  const auto last = tracker.step(robot.pose);
  EXPECT_TRUE(last.finished);
  EXPECT_EQ(last.power_left, 0);
  EXPECT_EQ(last.power_right, 0);
}

TEST(PathTracker, UsesAtan2AndTheCorrectClamp) {
  PathTracker tracker;
  const std::vector<Eigen::Vector2d> behind{{-1, 0}};
  tracker.set_waypoints(behind);
  const auto o = tracker.step(Pose{});
  EXPECT_EQ(o.error_deg, 180);  // C7: atan(0/-1) would say 0
  EXPECT_LE(o.w_deg_s, 360);
  EXPECT_GT(o.w_deg_s, 0);      // C8: not clamped to -L
  const std::vector<Eigen::Vector2d> ahead{{1, 0}};
  tracker.set_waypoints(ahead);
  const auto a = tracker.step(Pose{});
  EXPECT_EQ(a.error_deg, 0);
  EXPECT_NEAR(a.v_m_s, 0.15, 1e-12);  // min(0.25 * 1, 0.15)
  EXPECT_EQ(a.power_left, a.power_right);
}

TEST(DriveMixing, SoftSaturationKeepsTheSign) {
  EXPECT_NEAR(soft_saturation(-2.0), -(1 - std::exp(-1.6)), 1e-15);  // C9
  EXPECT_NEAR(soft_saturation(2.0), 1 - std::exp(-1.6), 1e-15);
  EXPECT_EQ(soft_saturation(0.0), 0.0);
  EXPECT_GT(soft_saturation(-100.0), -1.0 - 1e-15);
  MixingParams linear{Mixing::Linear, 100, 0.8, 10};
  EXPECT_EQ(wheel_power(5, linear), 50);
  EXPECT_EQ(wheel_power(-50, linear), -100);
  const auto w = wheel_speeds(0.1, 90, 0.028, 0.094);
  EXPECT_NEAR(w.left_rad_s, (0.1 - kPi / 2 * 0.047) / 0.028, 1e-12);
  EXPECT_NEAR(w.right_rad_s, (0.1 + kPi / 2 * 0.047) / 0.028, 1e-12);
}

TEST(LinearPid, ClampsAndDoesNotWindUp) {
  LinearPid pid{PidParams{1.0, 0.5, 0.0, -10, 10}};
  for (int i = 0; i < 100; ++i) EXPECT_LE(pid(100, 0), 10);
  EXPECT_LT(pid.integral(), 1.0);  // it did not integrate while saturated
  EXPECT_EQ(pid(0, 0), std::clamp(0.5 * pid.integral(), -10.0, 10.0));
  LinearPid pd{PidParams{2.0, 0.0, 3.0}};
  EXPECT_EQ(pd(1.0, -1.0), -1.0);
}

}  // namespace
}  // namespace nxtloop::control
