// SPDX-License-Identifier: GPL-3.0-or-later
// Whole experiments with the brick helper (protocol/helper/CONTRACT.md) on the emulated
// brick and the simulated clock: the helper's compiled .rxe (built by nbc) is uploaded to
// the emulator's flash, started, and its model answers by the contract. Replies a cycle,
// settling, the square path, the rate against direct mode, the fall-backs of auto mode,
// stale and foreign files, reuse of a running helper, USB's mailbox transport, the end.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <optional>

#include "daemon/loop/experiment.hpp"
#include "daemon/loop/run_loop.hpp"
#include "protocol/helper_client.hpp"
#include "sim/memory_link.hpp"
#include "sim/sim_clock.hpp"

namespace nxtloop::daemon {
namespace {

using namespace std::chrono_literals;
namespace helper = protocol::helper;

const std::vector<std::uint8_t>& helper_rxe() {
  static const auto file = [] {
    auto f = protocol::load_helper_file();
    EXPECT_TRUE(f.ok()) << (f ? "" : f.error());
    return f ? *f : std::vector<std::uint8_t>{};
  }();
  return file;
}

sim::InProcessBrickOptions brick(const std::string& latency, std::uint64_t seed = 1) {
  sim::InProcessBrickOptions o;
  o.latency = *sim::parse_link_latency(latency);
  o.seed = seed;
  return o;
}

ExperimentConfig orientation(LinkMode mode = LinkMode::Helper) {
  ExperimentConfig e;
  e.kind = ExperimentKind::Orientation;
  e.target_deg = 90;
  e.max_cycles = 0;
  e.max_duration_s = 4;
  e.mode = mode;
  e.helper_rxe = helper_rxe();
  return e;
}

ExperimentConfig square(LinkMode mode = LinkMode::Helper) {
  ExperimentConfig e;
  e.kind = ExperimentKind::Path;
  e.waypoints = {{1, 0}, {1, 1}, {0, 1}, {0, 0}};
  e.max_cycles = 0;
  e.max_duration_s = 60;
  e.mode = mode;
  e.helper_rxe = helper_rxe();
  return e;
}

struct Outcome {
  RunReport report;
  std::vector<TelemetryRow> rows;
  std::string mode_note;
  bool helper = false;
};

Outcome run_on(sim::InProcessBrick& emu, sim::SimClock& clock, const ExperimentConfig& cfg) {
  protocol::BrickClient client{emu.link()};
  auto writer = TelemetryWriter::open("", {}, true);
  EXPECT_TRUE(writer.ok());
  Experiment experiment{client, clock, cfg};
  std::atomic<int> stop{0};
  Outcome out;
  out.report = run_experiment(experiment, clock, **writer, stop);
  out.rows = (*writer)->finish();
  out.mode_note = experiment.mode_note();
  out.helper = out.report.helper;
  return out;
}

Outcome run(const sim::InProcessBrickOptions& o, const ExperimentConfig& cfg) {
  sim::SimClock clock;
  sim::InProcessBrick emu{o, clock};
  return run_on(emu, clock, cfg);
}

// Seconds from the loop's start until the error stays within 2 degrees; -1: never.
double settle_s(const std::vector<TelemetryRow>& rows) {
  std::optional<std::size_t> last_outside;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    if (std::abs(rows[i].error_deg) > 2.0) last_outside = i;
  }
  if (!last_outside) return 0;
  return *last_outside + 1 < rows.size() ? rows[*last_outside + 1].t_s : -1;
}

TEST(HelperMode, OrientationOverBluetoothAt50HzCostsNoReplyAndSettlesWithinTwoSeconds) {
  for (std::uint64_t seed : {1, 2, 3, 4}) {
    auto r = run(brick("bt", seed), orientation());
    ASSERT_TRUE(r.report.ok) << r.report.failure;
    ASSERT_TRUE(r.helper) << r.mode_note;
    EXPECT_DOUBLE_EQ(r.report.rate_hz, 50.0);
    ASSERT_GT(r.rows.size(), 150u);
    for (const auto& row : r.rows) EXPECT_EQ(row.replies, 0u) << "cycle " << row.cycle;
    const double s = settle_s(r.rows);
    EXPECT_GE(s, 0) << "seed " << seed;
    EXPECT_LE(s, 2.0) << "seed " << seed;
    EXPECT_TRUE(r.report.motors_stopped) << r.report.stop_failure;
    // The brick's own clock: one period between the samples the loop took.
    for (std::size_t i = 1; i < r.rows.size(); ++i) EXPECT_NEAR(r.rows[i].sample_dt_ms, 20.0, 20.5);
    EXPECT_GT(r.rows.back().link_ms, 0.0);
  }
}

TEST(HelperMode, TheSquarePathOverBluetoothEndsWithinThreeCentimetres) {
  sim::SimClock clock;
  sim::InProcessBrick emu{brick("bt"), clock};
  auto r = run_on(emu, clock, square());
  ASSERT_TRUE(r.report.ok) << r.report.failure;
  ASSERT_TRUE(r.helper) << r.mode_note;
  const auto& last = r.rows.back();
  EXPECT_LT(std::hypot(last.x_m, last.y_m), 0.03);
  // The robot itself, not only its odometry.
  EXPECT_LT(std::hypot(emu.brick().pose().x_m, emu.brick().pose().y_m), 0.05);
  for (const auto& row : r.rows) EXPECT_EQ(row.replies, 0u);
}

TEST(HelperMode, PathTrackingRunsAtLeastThreeTimesTheDirectRateOnTheSameLink) {
  auto direct = run(brick("bt"), square(LinkMode::Direct));
  auto helped = run(brick("bt"), square(LinkMode::Helper));
  ASSERT_TRUE(direct.report.ok) << direct.report.failure;
  ASSERT_TRUE(helped.report.ok) << helped.report.failure;
  EXPECT_FALSE(direct.helper);
  EXPECT_TRUE(helped.helper);
  // Cycles a second actually run, from the rows' times.
  const auto measured = [](const Outcome& o) {
    return static_cast<double>(o.rows.size() - 1) / (o.rows.back().t_s - o.rows.front().t_s);
  };
  EXPECT_GE(measured(helped), 3.0 * measured(direct))
      << "helper " << measured(helped) << " Hz, direct " << measured(direct) << " Hz";
}

TEST(HelperMode, AutoUsesTheHelperOnAStreamAndDirectCommandsOverUsb) {
  auto bt = run(brick("bt"), orientation(LinkMode::Auto));
  ASSERT_TRUE(bt.report.ok) << bt.report.failure;
  EXPECT_TRUE(bt.helper) << bt.mode_note;
  auto usb = run(brick("usb"), orientation(LinkMode::Auto));
  ASSERT_TRUE(usb.report.ok) << usb.report.failure;
  EXPECT_FALSE(usb.helper);
  EXPECT_NE(usb.mode_note.find("direct"), std::string::npos) << usb.mode_note;
}

TEST(HelperMode, OverUsbTheHelperCostsOneReplyACycle) {
  auto r = run(brick("usb"), orientation(LinkMode::Helper));
  ASSERT_TRUE(r.report.ok) << r.report.failure;
  ASSERT_TRUE(r.helper) << r.mode_note;
  EXPECT_EQ(r.report.helper ? helper::Transport::Mailbox : helper::Transport::Stream, helper::Transport::Mailbox);
  std::size_t fresh = 0;
  for (const auto& row : r.rows) {
    EXPECT_EQ(row.replies, 1u) << "cycle " << row.cycle;
    fresh += row.fresh == 1;
  }
  EXPECT_GT(fresh, r.rows.size() * 9 / 10);
  EXPECT_GE(settle_s(r.rows), 0);
  EXPECT_LE(settle_s(r.rows), 2.0);
}

TEST(HelperMode, AutoFallsBackToDirectCommandsWithOneLineWhenTheFlashIsFull) {
  auto o = brick("bt");
  o.robot.free_flash = 1000;  // less than the helper's size
  auto r = run(o, orientation(LinkMode::Auto));
  ASSERT_TRUE(r.report.ok) << r.report.failure;
  EXPECT_FALSE(r.helper);
  EXPECT_NE(r.mode_note.find("fell back"), std::string::npos) << r.mode_note;
  EXPECT_NE(r.mode_note.find("NO_SPACE"), std::string::npos) << r.mode_note;
  EXPECT_EQ(r.mode_note.find('\n'), std::string::npos);
  EXPECT_GE(settle_s(r.rows), 0);
  // With --mode helper the same brick is a failed set-up, said once.
  auto strict = run(o, orientation(LinkMode::Helper));
  EXPECT_FALSE(strict.report.ok);
  EXPECT_NE(strict.report.failure.find("NO_SPACE"), std::string::npos) << strict.report.failure;
}

TEST(HelperMode, AutoFallsBackWhenThereIsNoHelperFile) {
  auto cfg = orientation(LinkMode::Auto);
  cfg.helper_rxe.clear();
  cfg.helper_unavailable = "no file here";
  auto r = run(brick("bt"), cfg);
  ASSERT_TRUE(r.report.ok) << r.report.failure;
  EXPECT_FALSE(r.helper);
  EXPECT_NE(r.mode_note.find("no file here"), std::string::npos) << r.mode_note;
}

TEST(HelperMode, AStaleAndAForeignHelperFileAreReplaced) {
  sim::SimClock clock;
  sim::InProcessBrick emu{brick("bt"), clock};
  emu.brick().store_file("nxtloop_h0.rxe", std::vector<std::uint8_t>(300, 0x11));
  // A foreign file under the helper's name: another program of another size.
  std::vector<std::uint8_t> foreign{'M', 'i', 'n', 'd', 's', 't', 'o', 'r', 'm', 's', 'N', 'X', 'T'};
  foreign.resize(700, 0);
  emu.brick().store_file(std::string{helper::kFileName}, foreign);
  auto r = run_on(emu, clock, orientation(LinkMode::Auto));
  ASSERT_TRUE(r.report.ok) << r.report.failure;
  EXPECT_TRUE(r.helper) << r.mode_note;
  EXPECT_NE(r.mode_note.find("uploaded"), std::string::npos) << r.mode_note;
  EXPECT_FALSE(emu.brick().file("nxtloop_h0.rxe").has_value());
  auto stored = emu.brick().file(std::string{helper::kFileName});
  ASSERT_TRUE(stored.has_value());
  EXPECT_EQ(*stored, helper_rxe());
}

TEST(HelperMode, AForeignFileOfTheSameSizeThatDoesNotAnswerIsReplacedOnce) {
  sim::SimClock clock;
  sim::InProcessBrick emu{brick("bt"), clock};
  // Same size as ours, but not the helper (the emulator runs it as a plain program).
  std::vector<std::uint8_t> impostor(helper_rxe().size(), 0);
  std::copy_n("MindstormsNXT", 13, impostor.begin());
  emu.brick().store_file(std::string{helper::kFileName}, impostor);
  auto r = run_on(emu, clock, orientation(LinkMode::Auto));
  ASSERT_TRUE(r.report.ok) << r.report.failure;
  EXPECT_TRUE(r.helper) << r.mode_note;
  EXPECT_EQ(*emu.brick().file(std::string{helper::kFileName}), helper_rxe());
}

TEST(HelperMode, ARunningHelperIsFoundAndReusedWithItsCounts) {
  sim::SimClock clock;
  sim::InProcessBrick emu{brick("bt"), clock};
  {
    // A host that set the helper up, drove, and vanished without a word.
    protocol::BrickClient client{emu.link()};
    protocol::HelperClient h{client, clock};
    ASSERT_TRUE(h.install(helper_rxe()).ok());
    ASSERT_TRUE(h.start().ok());
    helper::HelloCommand hello;
    hello.nonce = 1;
    ASSERT_TRUE(h.handshake(hello).ok());
    ASSERT_TRUE(h.drive(60, 60).ok());
    clock.sleep_for(1s);
    emu.server().advance_to(clock.now());
  }
  const auto counted = emu.brick().motor(protocol::kPortA).output_state(protocol::kPortA).rotation_count;
  EXPECT_GT(counted, 30);
  auto r = run_on(emu, clock, square(LinkMode::Auto));
  ASSERT_TRUE(r.report.ok) << r.report.failure;
  EXPECT_TRUE(r.helper);
  EXPECT_NE(r.mode_note.find("reused"), std::string::npos) << r.mode_note;
  // The counts went on from where they were: the program was not restarted.
  EXPECT_GE(r.rows.front().tacho_a, counted);
}

TEST(HelperMode, TheEndOfARunStopsTheHelperAndLeavesTheMotorsStopped) {
  sim::SimClock clock;
  sim::InProcessBrick emu{brick("bt"), clock};
  auto r = run_on(emu, clock, orientation());
  ASSERT_TRUE(r.report.ok) << r.report.failure;
  EXPECT_TRUE(r.report.motors_stopped);
  clock.sleep_for(2s);
  emu.server().advance_to(clock.now());
  EXPECT_EQ(emu.brick().program_state(), sim::EmulatedBrick::ProgramState::None);
  for (std::uint8_t p = 0; p < 3; ++p) EXPECT_EQ(emu.brick().motor(p).output_state(p).power, 0) << int{p};
}

TEST(HelperMode, TheWatchdogStopsTheMotorsWhenTheHostFallsSilent) {
  sim::SimClock clock;
  sim::InProcessBrick emu{brick("bt"), clock};
  protocol::BrickClient client{emu.link()};
  protocol::HelperClient h{client, clock};
  ASSERT_TRUE(h.install(helper_rxe()).ok());
  ASSERT_TRUE(h.start().ok());
  helper::HelloCommand hello;
  hello.nonce = 9;
  hello.watchdog_ms = 250;
  ASSERT_TRUE(h.handshake(hello).ok());
  ASSERT_TRUE(h.drive(70, -70).ok());
  // Samples until the watchdog's flag shows; its brick time against the command's.
  std::optional<std::uint32_t> acked_at, tripped_at;
  for (int i = 0; i < 100 && !tripped_at; ++i) {
    auto s = h.next_sample(200ms);
    ASSERT_TRUE(s.ok()) << s.error().message();
    if (!acked_at && s->ack == h.last_seq()) acked_at = s->brick_ms;
    if (s->flags & helper::flag::kWatchdog) tripped_at = s->brick_ms;
  }
  ASSERT_TRUE(acked_at && tripped_at);
  std::printf("watchdog: the first frame with flag 1 is %u ms of brick time after the frame that acked the "
              "last command (watchdog 250 ms, period 20 ms)\n",
              *tripped_at - *acked_at);
  // The command was taken at most a period before the sample that acked it.
  EXPECT_LE(*tripped_at - *acked_at, 250u + 2 * 20u);
  EXPECT_GE(*tripped_at - *acked_at, 250u - 20u);
  EXPECT_EQ(emu.brick().motor(0).output_state(0).power, 0);
  EXPECT_EQ(emu.brick().program_state(), sim::EmulatedBrick::ProgramState::Running);
}

}  // namespace
}  // namespace nxtloop::daemon
