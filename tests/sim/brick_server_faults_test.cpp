// SPDX-License-Identifier: GPL-3.0-or-later
// Latency models and fault injection of the brick server, on the simulated clock.
#include <gtest/gtest.h>

#include "protocol/brick_client.hpp"
#include "sim/memory_link.hpp"
#include "sim/sim_clock.hpp"

namespace nxtloop::sim {
namespace {

using namespace protocol;
using namespace std::chrono_literals;

double ms_since(SimClock& c, Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(c.now() - t0).count();
}

TEST(LinkLatency, ParsesTheNamedModelsAndCustomNumbers) {
  EXPECT_EQ(parse_link_latency("bt")->gap_after_reply_ms, 30.0);
  EXPECT_EQ(parse_link_latency("usb")->reply_max_ms, 2.0);
  auto c = parse_link_latency("5:40");
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->reply_min_ms, 5.0);
  EXPECT_EQ(c->gap_after_reply_ms, 40.0);
  EXPECT_FALSE(parse_link_latency("fast").ok());
  EXPECT_FALSE(parse_link_latency("5:").ok());
}

TEST(LinkLatency, UsbRepliesTakeOneToTwoMilliseconds) {
  SimClock clock;
  InProcessBrick emu{{}, clock};
  BrickClient client{emu.link()};
  for (int i = 0; i < 50; ++i) {
    const auto t0 = clock.now();
    ASSERT_TRUE(client.get_battery_level().ok());
    EXPECT_GE(ms_since(clock, t0), 1.0);
    EXPECT_LE(ms_since(clock, t0), 2.0);
  }
}

TEST(LinkLatency, BluetoothWaitsThirtyMillisecondsBetweenAReplyAndTheNextCommand) {
  SimClock clock;
  InProcessBrickOptions o;
  o.latency = LinkLatency::bluetooth();
  InProcessBrick emu{o, clock};
  BrickClient client{emu.link()};
  ASSERT_TRUE(client.get_battery_level().ok());
  const auto t0 = clock.now();
  ASSERT_TRUE(client.get_battery_level().ok());
  EXPECT_GE(ms_since(clock, t0), 30.0 + 12.0);
  EXPECT_LE(ms_since(clock, t0), 30.0 + 18.0);
}

TEST(Faults, TheLinkDropsAfterNTelegrams) {
  SimClock clock;
  InProcessBrickOptions o;
  o.faults.drop_after_telegrams = 3;
  InProcessBrick emu{o, clock};
  BrickClient client{emu.link()};
  EXPECT_TRUE(client.get_battery_level().ok());
  EXPECT_TRUE(client.get_battery_level().ok());
  EXPECT_EQ(client.get_battery_level().error().code, Errc::Disconnected);
  EXPECT_EQ(client.get_battery_level().error().code, Errc::Disconnected);
}

TEST(Faults, TheLinkDropsAfterTSeconds) {
  SimClock clock;
  InProcessBrickOptions o;
  o.faults.drop_after_s = 1.0;
  InProcessBrick emu{o, clock};
  BrickClient client{emu.link()};
  EXPECT_TRUE(client.get_battery_level().ok());
  clock.advance(1s);
  EXPECT_EQ(client.get_battery_level().error().code, Errc::Disconnected);
}

TEST(Faults, CorruptedRepliesAreCaughtByTheDecoder) {
  SimClock clock;
  InProcessBrickOptions o;
  o.faults.corrupt_rate = 1.0;
  InProcessBrick emu{o, clock};
  BrickClient client{emu.link()};
  int failures = 0;
  for (int i = 0; i < 100; ++i) {
    auto s = client.get_output_state(kPortA);
    // A flipped bit in the payload decodes (to a wrong value); in the header it is an error.
    if (!s) ++failures;
  }
  EXPECT_GT(failures, 5);
}

TEST(Faults, DelaySpikesMakeTimeouts) {
  SimClock clock;
  InProcessBrickOptions o;
  o.faults.delay_spike_rate = 1.0;
  o.faults.delay_spike_ms = 500;
  InProcessBrick emu{o, clock};
  BrickClient client{emu.link(), ClientOptions{Milliseconds{100}}};
  auto b = client.get_battery_level();
  ASSERT_FALSE(b.ok());
  EXPECT_EQ(b.error().code, Errc::Timeout);
  clock.advance(1s);
  // The late reply is recognised and dropped; the next call with a long timeout succeeds.
  BrickClient patient{emu.link(), ClientOptions{Milliseconds{1000}}};
  EXPECT_TRUE(patient.get_battery_level().ok());
}

TEST(Faults, I2cBusErrorsAtARate) {
  SimClock clock;
  InProcessBrickOptions o;
  o.faults.i2c_error_rate = 0.5;
  InProcessBrick emu{o, clock};
  BrickClient client{emu.link()};
  ASSERT_TRUE(client.set_input_mode(0, SensorType::LowSpeed9V, sensor_mode::kRaw).ok());
  clock.advance(100ms);
  int bus_errors = 0;
  for (int i = 0; i < 200; ++i) {
    const std::array<std::uint8_t, 2> tx{0x02, 0x42};
    ASSERT_TRUE(client.ls_write(0, tx, 2, ReplyRequest::NotWanted).ok());
    clock.advance(10ms);
    auto r = client.ls_read(0);
    if (!r && r.error().is_status(Status::BusError)) ++bus_errors;
  }
  EXPECT_GT(bus_errors, 60);
  EXPECT_LT(bus_errors, 140);
}

TEST(Faults, BatterySags) {
  SimClock clock;
  InProcessBrickOptions o;
  o.robot.battery_mv = 8000;
  o.faults.battery_sag_mv_per_s = 100;
  InProcessBrick emu{o, clock};
  BrickClient client{emu.link()};
  clock.advance(10s);
  EXPECT_NEAR(client.get_battery_level()->millivolts, 7000, 2);
}

TEST(Faults, TheBrickFallsAsleep) {
  SimClock clock;
  InProcessBrickOptions o;
  o.faults.sleep_after_s = 2.0;
  InProcessBrick emu{o, clock};
  BrickClient client{emu.link()};
  EXPECT_TRUE(client.keep_alive().ok());
  clock.advance(3s);
  EXPECT_EQ(client.keep_alive().error().code, Errc::Disconnected);
}

}  // namespace
}  // namespace nxtloop::sim
