// SPDX-License-Identifier: GPL-3.0-or-later
#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>

#include "sim/robot_config.hpp"

namespace nxtloop::sim {
namespace {

std::string write_file(const std::string& text) {
  const std::string path = "/tmp/nxtloop-robot-" + std::to_string(::getpid()) + ".toml";
  std::ofstream{path} << text;
  return path;
}

TEST(RobotConfig, DefaultsAreThePapersRobot) {
  RobotConfig c;
  EXPECT_DOUBLE_EQ(c.wheel_radius_m, 0.028);
  EXPECT_DOUBLE_EQ(c.wheel_separation_m, 0.094);
  EXPECT_EQ(c.left_motor, 0);
  EXPECT_EQ(c.right_motor, 1);
  EXPECT_DOUBLE_EQ(c.compass.noise_deg, 0.5);
  EXPECT_DOUBLE_EQ(c.compass.refresh_hz, 100.0);
  EXPECT_GE(c.physics_hz, 1000.0);
}

TEST(RobotConfig, AFileOverridesWhatItNames) {
  const auto path = write_file("name = \"r2\"\nwheel_radius_m = 0.03\n[motor]\nbacklash_deg = 2\n[compass]\ninitial_heading_deg = 90\n");
  auto c = load_robot_config(path);
  ASSERT_TRUE(c.ok()) << c.error();
  EXPECT_EQ(c->name, "r2");
  EXPECT_DOUBLE_EQ(c->wheel_radius_m, 0.03);
  EXPECT_DOUBLE_EQ(c->wheel_separation_m, 0.094);
  EXPECT_DOUBLE_EQ(c->motor.backlash_deg, 2.0);
  EXPECT_DOUBLE_EQ(c->compass.initial_heading_deg, 90.0);
  ::unlink(path.c_str());
}

TEST(RobotConfig, ErrorsNameTheFileAndLine) {
  const auto path = write_file("name = \"r2\"\nwheel_radus_m = 0.03\n");
  auto c = load_robot_config(path);
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.error(), path + ":2: unknown key 'wheel_radus_m'");
  const auto p2 = write_file("[motor]\ntime_constant_s = \"fast\"\n");
  EXPECT_EQ(load_robot_config(p2).error(), p2 + ":2: time_constant_s must be a number");
  const auto p3 = write_file("wheel_radius_m = 7\n");
  EXPECT_NE(load_robot_config(p3).error().find(p3 + ":1: wheel_radius_m must be in"), std::string::npos);
  const auto p4 = write_file("name = \n");
  EXPECT_EQ(load_robot_config(p4).error().rfind(p4 + ":1:", 0), 0u);
  ::unlink(path.c_str());
}

}  // namespace
}  // namespace nxtloop::sim
