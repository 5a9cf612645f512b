// SPDX-License-Identifier: GPL-3.0-or-later
// nxtemu as a separate process: the project's own client over a real pseudo-terminal and
// over TCP, a whole conversation each (device info, firmware, battery, keep-alive, a motor
// run and brake with the tacho read back, the compass identified and read by polling).
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <thread>

#include "protocol/brick_client.hpp"
#include "protocol/hitechnic_compass.hpp"
#include "protocol/serial_link.hpp"
#include "protocol/tcp_link.hpp"
#include "tests/support/child_process.hpp"

namespace nxtloop::sim {
namespace {

using namespace protocol;
using namespace std::chrono_literals;
using testing::ChildProcess;

std::string temp_path(const std::string& stem) {
  return "/tmp/nxtloop-test-" + stem + "-" + std::to_string(::getpid());
}

// What a host library does with a brick, checked step by step.
void converse(Link& link, const std::string& expected_name) {
  BrickClient client{link, ClientOptions{Milliseconds{2000}}};
  auto info = client.get_device_info();
  ASSERT_TRUE(info.ok()) << info.error().message();
  EXPECT_EQ(info->name.view(), expected_name);
  EXPECT_EQ(info->bluetooth_address[0], 0x00);
  EXPECT_EQ(info->bluetooth_address[1], 0x16);
  EXPECT_EQ(info->bluetooth_address[2], 0x53);
  auto fw = client.get_firmware_version();
  ASSERT_TRUE(fw.ok());
  EXPECT_EQ(fw->firmware_major, 1);
  EXPECT_EQ(fw->firmware_minor, 28);
  EXPECT_EQ(fw->protocol_minor, 124);
  EXPECT_GT(client.get_battery_level()->millivolts, 4000);
  EXPECT_GT(client.keep_alive()->milliseconds, 0u);

  ASSERT_TRUE(client.set_output_state({kPortA, 80, output_mode::kMotorOn | output_mode::kBrake,
                                       RegulationMode::Idle, 0, RunState::Running, 0}).ok());
  std::this_thread::sleep_for(300ms);
  ASSERT_TRUE(client.set_output_state({kPortA, 0, output_mode::kMotorOn | output_mode::kBrake,
                                       RegulationMode::Idle, 0, RunState::Running, 0}).ok());
  std::this_thread::sleep_for(100ms);
  auto state = client.get_output_state(kPortA);
  ASSERT_TRUE(state.ok()) << state.error().message();
  EXPECT_GT(state->rotation_count, 50);  // it turned
  const auto stopped_at = state->rotation_count;
  std::this_thread::sleep_for(100ms);
  EXPECT_NEAR(client.get_output_state(kPortA)->rotation_count, stopped_at, 2);  // and it stays braked

  SteadyClock clock;
  HiTechnicCompass compass{client, clock};
  ASSERT_TRUE(compass.set_up().ok());
  auto id = compass.identify();
  ASSERT_TRUE(id.ok()) << id.error().message();
  EXPECT_EQ(id->sensor_type, "Compass");
  auto heading = compass.read_heading();
  ASSERT_TRUE(heading.ok()) << heading.error().message();
  EXPECT_GE(*heading, 0);
  EXPECT_LT(*heading, 360);
  auto status = client.ls_get_status(0);  // the LSGETSTATUS path too
  EXPECT_TRUE(status.ok() || status.error().is_status(Status::PendingCommunication));
}

TEST(Nxtemu, ServesAClientOnAPseudoTerminalThroughItsSymlink) {
  const auto path = temp_path("pty");
  ChildProcess emu{{NXTEMU_BIN, "--pty", path, "--name", "pty-brick", "--heading", "45"}};
  ASSERT_TRUE(emu.started());
  auto ready = emu.read_line(5s);
  ASSERT_TRUE(ready.has_value());
  EXPECT_EQ(ready->rfind("ready pty " + path, 0), 0u) << *ready;
  {
    auto link = open_serial(path);
    ASSERT_TRUE(link.ok()) << link.error().message();
    converse(**link, "pty-brick");
  }
  {
    // A second client after the first closed: the brick is still there.
    auto link = open_serial(path);
    ASSERT_TRUE(link.ok());
    BrickClient client{**link};
    EXPECT_TRUE(client.get_battery_level().ok());
  }
  EXPECT_EQ(emu.terminate(), 0);
  struct stat st {};
  EXPECT_NE(::lstat(path.c_str(), &st), 0) << "the symlink must be gone";
}

TEST(Nxtemu, ServesAClientOverTcp) {
  ChildProcess emu{{NXTEMU_BIN, "--tcp", "127.0.0.1:0", "--name", "tcp-brick", "--latency", "bt"}};
  auto ready = emu.read_line(5s);
  ASSERT_TRUE(ready.has_value());
  ASSERT_EQ(ready->rfind("ready tcp 127.0.0.1:", 0), 0u) << *ready;
  const auto port = static_cast<std::uint16_t>(std::stoi(ready->substr(ready->rfind(':') + 1)));
  auto link = open_tcp("127.0.0.1", port, Milliseconds{2000});
  ASSERT_TRUE(link.ok()) << link.error().message();
  converse(**link, "tcp-brick");
  EXPECT_EQ(emu.terminate(), 0);
}

TEST(Nxtemu, SeveralRunAtOnce) {
  ChildProcess a{{NXTEMU_BIN, "--tcp", "0", "--name", "a"}}, b{{NXTEMU_BIN, "--tcp", "0", "--name", "b"}};
  auto ra = a.read_line(5s), rb = b.read_line(5s);
  ASSERT_TRUE(ra && rb);
  for (auto [line, name] : {std::pair{*ra, "a"}, std::pair{*rb, "b"}}) {
    const auto port = static_cast<std::uint16_t>(std::stoi(line.substr(line.rfind(':') + 1)));
    auto link = open_tcp("127.0.0.1", port, Milliseconds{2000});
    ASSERT_TRUE(link.ok());
    BrickClient client{**link};
    EXPECT_EQ(client.get_device_info()->name.view(), name);
  }
}

TEST(Nxtemu, ADroppedLinkEndsTheSession) {
  ChildProcess emu{{NXTEMU_BIN, "--tcp", "0", "--drop-after-telegrams", "2"}};
  auto ready = emu.read_line(5s);
  ASSERT_TRUE(ready);
  const auto port = static_cast<std::uint16_t>(std::stoi(ready->substr(ready->rfind(':') + 1)));
  auto link = open_tcp("127.0.0.1", port, Milliseconds{2000});
  ASSERT_TRUE(link.ok());
  BrickClient client{**link, ClientOptions{Milliseconds{1000}}};
  EXPECT_TRUE(client.get_battery_level().ok());
  auto second = client.get_battery_level();
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(emu.wait(5s), 0);
}

TEST(Nxtemu, BadOptionsExitTwoWithAMessage) {
  ChildProcess none{{NXTEMU_BIN}};
  EXPECT_EQ(none.wait(5s), 2);
  ChildProcess bad{{NXTEMU_BIN, "--tcp", "0", "--latency", "warp"}};
  EXPECT_EQ(bad.wait(5s), 2);
}

}  // namespace
}  // namespace nxtloop::sim
