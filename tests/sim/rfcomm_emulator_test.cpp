// SPDX-License-Identifier: GPL-3.0-or-later
// The RFCOMM link's stream code (the StreamLink open_rfcomm returns once BlueZ has
// connected) against the emulated brick, through a socketpair standing in for the socket.
#include <gtest/gtest.h>
#include <sys/socket.h>

#include <atomic>
#include <thread>

#include "protocol/brick_client.hpp"
#include "protocol/hitechnic_compass.hpp"
#include "protocol/stream_link.hpp"
#include "sim/stream_server.hpp"

namespace nxtloop::sim {
namespace {

using namespace protocol;

struct RfcommPair {
  explicit RfcommPair(LinkLatency latency, FaultPlan faults = {})
      : brick(RobotConfig{}, 3), server(brick, std::move(latency), faults, 3, "rfcomm") {
    int fds[2];
    EXPECT_EQ(::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, fds), 0);
    brick_end.reset(fds[1]);
    link = std::make_unique<StreamLink>(UniqueFd{fds[0]}, "bt:00:16:53:0A:0B:0C");
    thread = std::thread{[this] { ended = serve_stream(server, brick_end.get(), clock, stop); }};
  }
  ~RfcommPair() {
    stop = true;
    if (thread.joinable()) thread.join();
  }
  SteadyClock clock;
  EmulatedBrick brick;
  BrickServer server;
  UniqueFd brick_end;
  std::unique_ptr<StreamLink> link;
  std::atomic<bool> stop{false};
  std::string ended;
  std::thread thread;
};

TEST(RfcommEmulator, AClientTalksToTheEmulatorThroughTheRfcommStreamCode) {
  RfcommPair pair{LinkLatency::bluetooth()};
  BrickClient client{*pair.link};
  auto info = client.get_device_info();
  ASSERT_TRUE(info.ok()) << info.error().message();
  EXPECT_EQ(info->name.view(), "NXT");
  HiTechnicCompass compass{client, pair.clock};
  ASSERT_TRUE(compass.set_up().ok());
  ASSERT_TRUE(compass.identify().ok());
  EXPECT_TRUE(compass.read_heading().ok());
}

TEST(RfcommEmulator, PipelinedRequestsOverTheStreamComeBackInOrder) {
  RfcommPair pair{LinkLatency::bluetooth()};
  BrickClient client{*pair.link};
  ASSERT_TRUE(client.request(GetOutputState{kPortA}).ok());
  ASSERT_TRUE(client.request(GetOutputState{kPortB}).ok());
  ASSERT_TRUE(client.request(GetBatteryLevel{}).ok());
  EXPECT_EQ(client.collect<GetOutputState>()->port, kPortA);
  EXPECT_EQ(client.collect<GetOutputState>()->port, kPortB);
  EXPECT_EQ(client.collect<GetBatteryLevel>()->millivolts, 8200);
}

TEST(RfcommEmulator, ADroppedLinkIsSeenAsADisconnect) {
  FaultPlan f;
  f.drop_after_telegrams = 2;
  RfcommPair pair{LinkLatency::none(), f};
  BrickClient client{*pair.link, ClientOptions{Milliseconds{500}}};
  EXPECT_TRUE(client.get_battery_level().ok());
  EXPECT_FALSE(client.get_battery_level().ok());
  pair.thread.join();  // the server ends by itself
  pair.thread = std::thread{};
  EXPECT_EQ(pair.ended.rfind("link dropped", 0), 0u) << pair.ended;
  pair.brick_end.reset();
  EXPECT_EQ(client.get_battery_level().error().code, Errc::Disconnected);
}

}  // namespace
}  // namespace nxtloop::sim
