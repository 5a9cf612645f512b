// SPDX-License-Identifier: GPL-3.0-or-later
// The host killed with SIGKILL in the middle of a helper run, over a real stream link:
// nxtemu on a pseudo-terminal (as /dev/rfcommN would be) holding the helper's file, nxtloop
// on the real clock. Outcomes only (the machine's timer wake-ups are late by milliseconds):
// after the kill the helper's watchdog has stopped the motors, the helper still runs (so the
// counts are kept), its frames say why the motors stopped, and the next run finds it
// running and reuses it. The watchdog's timing on the brick's clock is asserted on the
// simulated clock (helper_mode_test.cpp).
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <cstdio>
#include <thread>

#include "daemon/loop/brick_connection.hpp"
#include "protocol/brick_client.hpp"
#include "protocol/brick_spec.hpp"
#include "protocol/helper_client.hpp"
#include "tests/support/child_process.hpp"

namespace nxtloop::daemon {
namespace {

using namespace std::chrono_literals;
namespace helper = protocol::helper;

TEST(HelperKill, AKilledHostLeavesTheMotorsStoppedByTheWatchdogAndTheHelperRunning) {
  const auto stem = "/tmp/nxtloop-helper-kill-" + std::to_string(::getpid());
  const auto pty = stem + ".pty";
  testing::ChildProcess emu{
      {NXTEMU_BIN, "--pty", pty, "--latency", "bt", "--file", NXTLOOP_HELPER_RXE_PATH}};
  ASSERT_TRUE(emu.started());
  ASSERT_TRUE(emu.read_line(10s).has_value());

  testing::ChildProcess host{{"/bin/sh", "-c", "exec \"$0\" \"$@\" 2>&1", NXTLOOP_BIN, "run",
                              "path", "--waypoints", "3,0", "--brick", "tty:" + pty, "--mode",
                              "helper", "--duration", "60", "--no-progress"}};
  ASSERT_TRUE(host.started());
  std::string out;
  bool helper_mode = false;
  while (auto line = host.read_line(30s)) {
    out += *line + "\n";
    if (line->find("nxtloop: mode: helper") != std::string::npos) {
      helper_mode = true;
      break;
    }
  }
  ASSERT_TRUE(helper_mode) << out;
  std::this_thread::sleep_for(1500ms);  // the robot drives towards (3, 0)
  const auto killed = std::chrono::steady_clock::now();
  ASSERT_EQ(::kill(host.pid(), SIGKILL), 0);
  EXPECT_NE(host.wait(10s), 0);
  {
    protocol::SteadyClock clock;
    auto spec = protocol::parse_brick_spec("tty:" + pty);
    ASSERT_TRUE(spec.ok());
    auto connection = connect_brick(*spec, clock);
    ASSERT_TRUE(connection.ok()) << connection.error().message();
    protocol::BrickClient client{connection->link(), protocol::ClientOptions{1000ms, &clock}};
    // When the motors stop, as seen from here (printed for the record, not asserted: the
    // machine's timers are late by milliseconds; the brick-clock bound is asserted on the
    // simulated clock, helper_mode_test.cpp).
    for (int i = 0; i < 300; ++i) {
      auto state = client.get_output_state(protocol::kPortA);
      if (state && state->power == 0) {
        std::printf("motors stopped %.0f ms after the SIGKILL (watchdog 250 ms, period 10 ms)\n",
                    std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - killed).count());
        break;
      }
    }
    // Well past the watchdog and a brick period, whatever the timers do.
    std::this_thread::sleep_for(1000ms);
    client.discard_frames();
    auto name = client.get_current_program_name();
    ASSERT_TRUE(name.ok()) << name.error().message();
    EXPECT_EQ(name->file_name.view(), helper::kFileName);
    auto a = client.get_output_state(protocol::kPortA);
    ASSERT_TRUE(a.ok()) << a.error().message();
    EXPECT_EQ(a->power, 0);
    EXPECT_GT(a->rotation_count, 90) << "the robot had driven";
    // The helper still samples, with the watchdog's flag, and the wheels stand still.
    protocol::HelperClient h{client, clock};
    auto first = h.next_sample(1000ms);
    ASSERT_TRUE(first.ok()) << first.error().message();
    EXPECT_TRUE(first->flags & helper::flag::kWatchdog);
    std::this_thread::sleep_for(300ms);
    client.discard_frames();
    auto later = h.next_sample(1000ms);
    ASSERT_TRUE(later.ok()) << later.error().message();
    EXPECT_TRUE(later->flags & helper::flag::kWatchdog);
    EXPECT_GT(later->brick_ms, first->brick_ms);
    EXPECT_EQ(later->left_count, first->left_count);
    EXPECT_EQ(later->right_count, first->right_count);
    EXPECT_EQ(later->left_count, a->rotation_count);
  }  // the test's own connection closes

  // The next run finds the helper running and goes on with it.
  testing::ChildProcess again{{"/bin/sh", "-c", "exec \"$0\" \"$@\" 2>&1", NXTLOOP_BIN, "run",
                               "orientation", "--target", "45", "--brick", "tty:" + pty,
                               "--duration", "2", "--no-progress"}};
  ASSERT_TRUE(again.started());
  std::string out2;
  while (auto line = again.read_line(60s))
    out2 += *line + "\n";
  EXPECT_EQ(again.wait(30s), 0) << out2;
  EXPECT_NE(out2.find("reused"), std::string::npos) << out2;
  EXPECT_NE(out2.find("replies/cycle    0.00 mean"), std::string::npos) << out2;
  EXPECT_EQ(emu.terminate(), 0);
}

}  // namespace
}  // namespace nxtloop::daemon
