// SPDX-License-Identifier: GPL-3.0-or-later
// The HiTechnic compass driver against a scripted I2C peer.
#include <gtest/gtest.h>

#include "protocol/hitechnic_compass.hpp"
#include "tests/support/fake_i2c_brick.hpp"
#include "sim/sim_clock.hpp"

namespace nxtloop::protocol {
namespace {

using testing::Bytes;
using testing::FakeI2cBrick;
using testing::ScriptedLink;

struct Rig {
  explicit Rig(FakeI2cBrick b) : brick(std::move(b)), link(brick.script()), client(link), compass(client, clock) {}
  FakeI2cBrick brick;
  ScriptedLink link;
  BrickClient client;
  sim::SimClock clock;  // time moves only when the driver waits
  HiTechnicCompass compass;
};

TEST(HiTechnicCompass, SetUpConfiguresTheI2cPortThenSettlesAndFlushes) {
  Rig rig{FakeI2cBrick::compass(0)};
  ASSERT_TRUE(rig.compass.set_up().ok());
  EXPECT_EQ(rig.brick.port_type, SensorType::LowSpeed9V);
  EXPECT_EQ(rig.link.sent[0], (Bytes{0x00, 0x05, 0x00, 0x0b, 0x00}));
  EXPECT_EQ(rig.clock.now().time_since_epoch(), std::chrono::milliseconds{100});
  EXPECT_EQ(rig.link.sent[1], (Bytes{0x00, 0x0e, 0x00}));
  EXPECT_EQ(rig.link.sent[2], (Bytes{0x00, 0x10, 0x00}));
}

TEST(HiTechnicCompass, IdentifiesAHiTechnicCompass) {
  Rig rig{FakeI2cBrick::compass(0)};
  ASSERT_TRUE(rig.compass.set_up().ok());
  auto id = rig.compass.identify();
  ASSERT_TRUE(id.ok()) << id.error().message();
  EXPECT_EQ(id->version, "\xfdV1.23");
  EXPECT_EQ(id->manufacturer, "HiTechnc");
  EXPECT_EQ(id->sensor_type, "Compass");
}

TEST(HiTechnicCompass, AcceptsTheUpperCaseManufacturerOfLaterUnits) {
  auto brick = FakeI2cBrick::compass(0);
  brick.set_string(0x08, "HITECHNC");
  Rig rig{brick};
  ASSERT_TRUE(rig.compass.set_up().ok());
  EXPECT_TRUE(rig.compass.identify().ok());
}

TEST(HiTechnicCompass, RefusesASensorThatIsNotACompass) {
  auto brick = FakeI2cBrick::compass(0);
  brick.set_string(0x10, "Accel.  ");
  Rig rig{brick};
  ASSERT_TRUE(rig.compass.set_up().ok());
  auto id = rig.compass.identify();
  ASSERT_FALSE(id.ok());
  EXPECT_EQ(id.error().code, Errc::NotACompass);
  auto other = FakeI2cBrick::compass(0);
  other.set_string(0x08, "mndsnsrs");
  Rig rig2{other};
  ASSERT_TRUE(rig2.compass.set_up().ok());
  EXPECT_EQ(rig2.compass.identify().error().code, Errc::NotACompass);
}

TEST(HiTechnicCompass, ReadsTheHeadingAsOneTwoByteTransactionPolledWhilePending) {
  Rig rig{FakeI2cBrick::compass(271)};
  rig.brick.pending_answers = 3;
  ASSERT_TRUE(rig.compass.set_up().ok());
  const auto before = rig.link.sent.size();
  auto heading = rig.compass.read_heading();
  ASSERT_TRUE(heading.ok()) << heading.error().message();
  EXPECT_EQ(*heading, 271);
  EXPECT_EQ(rig.compass.polls_of_last_read(), 4);
  // LSWRITE without reply, [0x02, 0x42], rx 2; then LSREAD only, never LSGETSTATUS.
  EXPECT_EQ(rig.link.sent[before], (Bytes{0x80, 0x0f, 0x00, 0x02, 0x02, 0x02, 0x42}));
  for (std::size_t i = before + 1; i < rig.link.sent.size(); ++i) {
    EXPECT_EQ(rig.link.sent[i], (Bytes{0x00, 0x10, 0x00}));
  }
}

TEST(HiTechnicCompass, AReadyBusCostsOneReply) {
  Rig rig{FakeI2cBrick::compass(359)};
  rig.brick.pending_answers = 0;
  ASSERT_TRUE(rig.compass.set_up().ok());
  const auto replies = rig.client.replies_received();
  EXPECT_EQ(*rig.compass.read_heading(), 359);
  EXPECT_EQ(rig.client.replies_received() - replies, 1u);
}

TEST(HiTechnicCompass, ABusErrorIsReported) {
  Rig rig{FakeI2cBrick::compass(10)};
  rig.brick.bus_error = true;
  ASSERT_TRUE(rig.compass.set_up().ok());
  auto heading = rig.compass.read_heading();
  ASSERT_FALSE(heading.ok());
  EXPECT_TRUE(heading.error().is_status(Status::BusError));
}

TEST(HiTechnicCompass, NoDeviceAtTheAddressIsABusError) {
  auto brick = FakeI2cBrick::compass(10);
  brick.device_address = 0x04;
  Rig rig{brick};
  ASSERT_TRUE(rig.compass.set_up().ok());
  EXPECT_TRUE(rig.compass.identify().error().is_status(Status::BusError));
}

TEST(HiTechnicCompass, APortNotSetUpAnswersChannelNotConfigured) {
  Rig rig{FakeI2cBrick::compass(10)};
  auto heading = rig.compass.read_heading();
  ASSERT_FALSE(heading.ok());
  EXPECT_TRUE(heading.error().is_status(Status::ChannelNotConfigured));
}

TEST(HiTechnicCompass, ATransactionPendingForeverRunsOutOfBudget) {
  Rig rig{FakeI2cBrick::compass(10)};
  rig.brick.pending_answers = 1000;
  ASSERT_TRUE(rig.compass.set_up().ok());
  auto heading = rig.compass.read_heading();
  ASSERT_FALSE(heading.ok());
  EXPECT_EQ(heading.error().code, Errc::Timeout);
  EXPECT_EQ(rig.compass.polls_of_last_read(), rig.compass.options().max_polls);
}

TEST(HiTechnicCompass, CalibrationWritesTheModeRegister) {
  Rig rig{FakeI2cBrick::compass(10)};
  ASSERT_TRUE(rig.compass.set_up().ok());
  ASSERT_TRUE(rig.compass.start_calibration().ok());
  EXPECT_EQ(rig.brick.registers[0x41], 0x43);
  ASSERT_TRUE(rig.compass.stop_calibration().ok());
  EXPECT_EQ(rig.brick.registers[0x41], 0x00);
}

TEST(HiTechnicCompass, AFailedCalibrationIsReported) {
  auto brick = FakeI2cBrick::compass(10);
  brick.calibration_fails = true;
  Rig rig{brick};
  ASSERT_TRUE(rig.compass.set_up().ok());
  ASSERT_TRUE(rig.compass.start_calibration().ok());
  auto stopped = rig.compass.stop_calibration();
  ASSERT_FALSE(stopped.ok());
  EXPECT_EQ(stopped.error().code, Errc::CalibrationFailed);
}

}  // namespace
}  // namespace nxtloop::protocol
