// SPDX-License-Identifier: GPL-3.0-or-later
// Whole experiments on the emulated brick, on the simulated clock: the paper's results,
// replies per cycle, the failsafe on every way of ending, determinism.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <csignal>
#include <fstream>
#include <regex>
#include <sstream>
#include <thread>

#include "control/motor_power.hpp"
#include "daemon/cli/run_command.hpp"
#include "sim/memory_link.hpp"
#include "sim/sim_clock.hpp"

namespace nxtloop::daemon {
namespace {

using namespace std::chrono_literals;

std::string temp_csv(const std::string& stem) {
  return "/tmp/nxtloop-run-" + stem + "-" + std::to_string(::getpid()) + ".csv";
}

std::vector<std::vector<std::string>> read_csv(const std::string& path) {
  std::ifstream f{path};
  std::vector<std::vector<std::string>> rows;
  std::string line;
  std::getline(f, line);  // header
  while (std::getline(f, line)) {
    std::vector<std::string> cells;
    std::stringstream ss{line};
    std::string cell;
    while (std::getline(ss, cell, ',')) cells.push_back(cell);
    if (!line.empty() && line.back() == ',') cells.emplace_back();
    rows.push_back(cells);
  }
  return rows;
}

// Columns of kTelemetryHeader.
enum Col { kCycle, kT, kHeading, kTarget, kError, kRate, kU, kPowerA, kPowerB, kTachoA, kTachoB, kX, kY, kTheta,
           kTargetX, kTargetY, kDistance, kLate, kReplies, kBusy };

struct Ran {
  int status;
  std::string out, err;
  std::vector<std::vector<std::string>> rows;
};

Ran run(RunOptions o, const std::string& stem) {
  o.csv = temp_csv(stem);
  o.progress = false;
  std::atomic<int> stop{0};
  std::FILE* out = std::tmpfile();
  std::FILE* err = std::tmpfile();
  Ran r;
  r.status = run_run(o, stop, out, err);
  auto slurp = [](std::FILE* f) {
    std::string s;
    std::rewind(f);
    char buf[1024];
    while (std::fgets(buf, sizeof buf, f)) s += buf;
    std::fclose(f);
    return s;
  };
  r.out = slurp(out), r.err = slurp(err);
  r.rows = read_csv(o.csv);
  ::unlink(o.csv.c_str());
  return r;
}

RunOptions orientation(double target = 90) {
  RunOptions o;
  o.experiment.kind = ExperimentKind::Orientation;
  o.experiment.target_deg = target;
  o.experiment.max_cycles = 300;
  return o;
}

RunOptions square() {
  RunOptions o;
  o.experiment.kind = ExperimentKind::Path;
  o.experiment.waypoints = {{1, 0}, {1, 1}, {0, 1}, {0, 0}};
  o.experiment.path.tolerance_m = 0.02;
  o.experiment.max_cycles = 0;
  o.experiment.max_duration_s = 60;
  return o;
}

TEST(RunOrientation, SettlesWithinTwoDegreesFromNinetyAndStaysThere) {
  auto r = run(orientation(), "orient");
  ASSERT_EQ(r.status, 0) << r.err;
  ASSERT_EQ(r.rows.size(), 300u);
  EXPECT_EQ(std::stod(r.rows[0][kError]), 90.0);
  for (std::size_t i = 150; i < r.rows.size(); ++i) {  // from about 1.6 s at the probed 96 Hz
    EXPECT_LE(std::abs(std::stod(r.rows[i][kError])), 2.0) << "cycle " << i;
  }
  EXPECT_NE(r.out.find("settled (2 deg)  after"), std::string::npos) << r.out;
}

TEST(RunOrientation, CostsOneReplyACycle) {
  auto r = run(orientation(), "orient-replies");
  ASSERT_EQ(r.status, 0) << r.err;
  for (std::size_t i = 10; i < r.rows.size(); ++i) EXPECT_EQ(r.rows[i][kReplies], "1") << "cycle " << i;
}

// Every summary says what the run cost the host over its cycles after the tenth (issue 13),
// and a run too short to have any says nothing.
TEST(RunSummary, TheHostCostLineCountsTheSteadyCycles) {
  auto r = run(orientation(), "orient-cost");
  ASSERT_EQ(r.status, 0) << r.err;
  const std::regex line{R"(host cost        (\d+) us CPU a cycle \(user \+ system, whole process\), ([\d.]+) voluntary and )"
                        R"(([\d.]+) involuntary context switches a cycle; cycles 10 to 300, start-up left out)"};
  std::smatch m;
  ASSERT_TRUE(std::regex_search(r.out, m, line)) << r.out;
  EXPECT_GE(std::stod(m[2]), 0.0);
  auto o = orientation();
  o.experiment.max_cycles = HostCost::kHostCostWarmup;
  auto short_run = run(o, "orient-cost-short");
  ASSERT_EQ(short_run.status, 0) << short_run.err;
  EXPECT_EQ(short_run.out.find("host cost"), std::string::npos) << short_run.out;
}

// Issue 11's matrix: every latency model, the link's own rate and 10-100 Hz. Columns kT is
// when the cycle's reading arrived; lateness stays under a period whatever the rate asked.
struct Settling {
  double settle_s = -1;  // -1: never within 2 degrees for good
  double overshoot_deg = 0;
  double max_late_ms = 0;
  double replies_per_cycle = 0;
};

Settling settling(const Ran& r) {
  Settling out;
  double replies = 0;
  std::optional<std::size_t> last_outside;
  for (std::size_t i = 0; i < r.rows.size(); ++i) {
    const double e = std::stod(r.rows[i][kError]);
    out.overshoot_deg = std::max(out.overshoot_deg, -e);  // from +90: overshoot is e < 0
    if (std::abs(e) > 2.0) last_outside = i;
    out.max_late_ms = std::max(out.max_late_ms, std::stod(r.rows[i][kLate]));
    replies += std::stod(r.rows[i][kReplies]);
  }
  if (!last_outside) out.settle_s = 0;
  else if (*last_outside + 1 < r.rows.size()) out.settle_s = std::stod(r.rows[*last_outside + 1][kT]);
  out.replies_per_cycle = replies / static_cast<double>(r.rows.size());
  return out;
}

TEST(RunOverDelay, TheLinksOwnRateSettlesOnEveryLatencyModel) {
  for (const std::string latency : {"none", "usb", "bt", "30:0"}) {
    for (std::uint64_t seed : {1, 2, 3}) {
      auto o = orientation();
      o.experiment.max_cycles = 0;
      o.experiment.max_duration_s = 6;
      o.emu_latency = latency;
      o.experiment.mode = LinkMode::Direct;
      o.seed = seed;
      auto r = run(o, "delay-auto");
      ASSERT_EQ(r.status, 0) << r.err;
      const auto s = settling(r);
      EXPECT_GE(s.settle_s, 0) << latency << " seed " << seed << " never settled";
      EXPECT_LE(s.settle_s, 3.0) << latency << " seed " << seed;
      EXPECT_LE(s.overshoot_deg, 5.0) << latency << " seed " << seed;
      EXPECT_LE(s.replies_per_cycle, 1.0) << latency;
      EXPECT_NE(r.out.find("chosen by the link probe"), std::string::npos) << r.out;
    }
  }
}

TEST(RunOverDelay, AnyRateKeepsLatenessUnderAPeriodAndOneReplyACycle) {
  for (const std::string latency : {"none", "usb", "bt"}) {
    for (double rate : {10.0, 20.0, 50.0, 100.0}) {
      auto o = orientation();
      o.experiment.rate_auto = false;
      o.experiment.rate_hz = rate;
      o.experiment.max_cycles = 0;
      o.experiment.max_duration_s = 8;
      o.experiment.mode = LinkMode::Direct;  // direct commands' rates (helper_mode_test.cpp has the helper's)
      o.emu_latency = latency;
      auto r = run(o, "delay-rate");
      ASSERT_EQ(r.status, 0) << r.err;
      const auto s = settling(r);
      EXPECT_LT(s.max_late_ms, 1000.0 / rate) << latency << " at " << rate << " Hz";
      EXPECT_LE(s.replies_per_cycle, 1.0) << latency << " at " << rate << " Hz";
      EXPECT_GE(s.settle_s, 0) << latency << " at " << rate << " Hz never settled";
      // Beyond what the link sustains: one warning at the start and a line in the summary.
      // The probe finds about 15 Hz over bt, 96 Hz over usb and 114 Hz with no latency.
      const bool over = (latency == "bt" && rate >= 20) || (latency == "usb" && rate >= 100);
      EXPECT_EQ(r.err.find("nxtloop: warning: --rate") != std::string::npos, over) << latency << " " << rate << r.err;
      EXPECT_EQ(r.out.find("warning ") != std::string::npos, over) << r.out;
      if (over) {
        EXPECT_NE(r.out.find("deadlines skipped"), std::string::npos);
      }
    }
  }
}

TEST(RunOverDelay, PathRepliesACycleOnEveryLatencyModel) {
  for (const std::string latency : {"none", "usb", "bt"}) {
    for (const auto source : {HeadingSource::Odometry, HeadingSource::Fused}) {
      auto o = square();
      o.experiment.path.tolerance_m = 0.03;  // the default
      o.experiment.heading_source = source;
      o.emu_latency = latency;
      o.experiment.mode = LinkMode::Direct;
      auto r = run(o, "delay-path");
      ASSERT_EQ(r.status, 0) << r.err;
      const auto s = settling(r);
      EXPECT_LE(s.replies_per_cycle, source == HeadingSource::Odometry ? 1.05 : 2.05) << latency;
      EXPECT_LT(std::hypot(std::stod(r.rows.back()[kX]), std::stod(r.rows.back()[kY])), 0.05) << latency;
    }
  }
}

TEST(RunPath, ASquareEndsWithinThreeCentimetresOfTheLastWaypoint) {
  auto r = run(square(), "square");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto& last = r.rows.back();
  EXPECT_LT(std::hypot(std::stod(last[kX]), std::stod(last[kY])), 0.03);
  EXPECT_EQ(last[kPowerA], "0.000");
  EXPECT_EQ(last[kPowerB], "0.000");
  // Odometry as the heading source: one reply a cycle, both motors' counters in one READ
  // IO MAP.
  for (const auto& row : r.rows) EXPECT_EQ(row[kReplies], "1");
}

TEST(RunPath, TheCompassAsHeadingSourceCostsASecondReply) {
  auto o = square();
  o.experiment.heading_source = HeadingSource::Fused;
  auto r = run(o, "fused");
  ASSERT_EQ(r.status, 0) << r.err;
  for (std::size_t i = 10; i < r.rows.size(); ++i) EXPECT_EQ(r.rows[i][kReplies], "2") << "cycle " << i;
  EXPECT_LT(std::hypot(std::stod(r.rows.back()[kX]), std::stod(r.rows.back()[kY])), 0.03);
}

TEST(RunFailsafe, ADroppedLinkEndsCleanlyWithTheCsvCompleteUpToIt) {
  auto o = orientation();
  o.emu_faults.drop_after_telegrams = 200;  // set-up takes some, then ~4 a cycle
  o.timeout_ms = 200;
  auto r = run(o, "drop");
  EXPECT_EQ(r.status, 1);
  // One line for the failure (after the one naming the mode auto chose).
  const auto failure = r.err.substr(r.err.find('\n') + 1);
  EXPECT_EQ(r.err.rfind("nxtloop: mode: direct commands", 0), 0u) << r.err;
  EXPECT_EQ(std::count(failure.begin(), failure.end(), '\n'), 1) << r.err;
  EXPECT_EQ(failure.rfind("nxtloop: brick emu: ", 0), 0u) << r.err;
  ASSERT_GT(r.rows.size(), 10u);
  EXPECT_LT(r.rows.size(), 300u);
  for (std::size_t i = 0; i < r.rows.size(); ++i) EXPECT_EQ(std::stoul(r.rows[i][kCycle]), i);
}

// A compass reply lost after the brick executed the LSREAD: the bytes are gone (c_cmd.c
// RC_LS_READ consumes them). The next cycle must start a new transaction rather than poll
// an empty channel for ever (the firmware audit's side finding).
TEST(RunRecovery, ALostCompassReplyLeadsToANewRequestNotAFailedRun) {
  for (const auto kind : {ExperimentKind::Orientation, ExperimentKind::Path}) {
    auto o = kind == ExperimentKind::Orientation ? orientation() : square();
    if (kind == ExperimentKind::Path) {
      o.experiment.heading_source = HeadingSource::Fused;
      o.experiment.max_cycles = 600;
    }
    o.emu_faults.reply_loss_rate = 0.01;  // the brick executes, the reply never comes
    o.timeout_ms = 50;
    auto r = run(o, "lost-compass");
    EXPECT_EQ(r.status, 0) << r.err << r.out;
    const auto timeouts = r.out.find(" timeouts");
    ASSERT_NE(timeouts, std::string::npos) << r.out;
    const auto count_at = r.out.rfind(' ', timeouts - 1);
    EXPECT_GT(std::stoi(r.out.substr(count_at + 1, timeouts - count_at - 1)), 0) << r.out;
  }
}

TEST(RunFailsafe, GarbageRepliesEndCleanly) {
  auto o = orientation();
  o.emu_faults.corrupt_rate = 0.3;
  auto r = run(o, "garbage");
  EXPECT_EQ(r.status, 1);
  // One line for the failure, the last (after the mode's, when set-up got that far).
  ASSERT_FALSE(r.err.empty());
  const auto last = r.err.substr(r.err.rfind('\n', r.err.size() - 2) == std::string::npos
                                     ? 0
                                     : r.err.rfind('\n', r.err.size() - 2) + 1);
  EXPECT_EQ(last.rfind("nxtloop: brick emu: ", 0), 0u) << r.err;
  EXPECT_LE(std::count(r.err.begin(), r.err.end(), '\n'), 2) << r.err;
  EXPECT_EQ(r.err.find("nxtloop: brick emu: "), r.err.rfind("nxtloop: brick emu: ")) << r.err;
}

TEST(RunDeterminism, TheSameSeedGivesTheSameCsv) {
  auto a = run(orientation(), "seed-a");
  auto b = run(orientation(), "seed-b");
  ASSERT_EQ(a.status, 0);
  EXPECT_EQ(a.rows, b.rows);
  auto o = orientation();
  o.seed = 2;
  EXPECT_NE(run(o, "seed-c").rows, a.rows);
}

TEST(RunOptions, BadOptionsExitTwo) {
  auto o = orientation();
  o.brick = "serial:/dev/ttyS0";
  EXPECT_EQ(run(o, "bad1").status, 2);
  o = orientation();
  o.brick = "tcp:127.0.0.1:1";
  o.clock = "sim";
  EXPECT_EQ(run(o, "bad2").status, 2);
  o = orientation();
  o.experiment.rate_hz = 0;
  EXPECT_EQ(run(o, "bad3").status, 2);
}

// The failsafe seen from the brick: each way out leaves its motors at power 0, braked.
struct Rig {
  explicit Rig(sim::FaultPlan faults = {}, protocol::Milliseconds timeout = protocol::Milliseconds{1000})
      : emu([&] {
          sim::InProcessBrickOptions o;
          o.faults = faults;
          return o;
        }(), clock),
        client(emu.link(), protocol::ClientOptions{timeout}) {}
  sim::SimClock clock;
  sim::InProcessBrick emu;
  protocol::BrickClient client;

  void expect_stopped() {
    clock.advance(500ms);
    emu.server().advance_to(clock.now());
    for (std::uint8_t p = 0; p < 3; ++p) {
      const auto s = emu.brick().motor(p).output_state(p);
      EXPECT_EQ(s.power, 0) << "port " << int(p);
      EXPECT_TRUE(s.mode & protocol::output_mode::kBrake) << "port " << int(p);
      EXPECT_NEAR(emu.brick().motor(p).speed_deg_s(), 0.0, 1.0) << "port " << int(p);
    }
  }
};

RunReport run_rig(Rig& rig, ExperimentConfig cfg, std::atomic<int>& stop, int stop_after_rows = -1) {
  Experiment e{rig.client, rig.clock, cfg};
  std::atomic<int> rows{0};
  auto writer = TelemetryWriter::open("", [&](const TelemetryRow&) {
    if (++rows == stop_after_rows) stop = SIGINT;
  });
  auto report = run_experiment(e, rig.clock, **writer, stop);
  (*writer)->finish();
  return report;
}

TEST(RunFailsafe, TheEndOfARunStopsTheMotors) {
  Rig rig;
  ExperimentConfig cfg;
  cfg.max_cycles = 20;  // mid-turn, motors at full power
  std::atomic<int> stop{0};
  const auto report = run_rig(rig, cfg, stop);
  EXPECT_TRUE(report.ok);
  EXPECT_TRUE(report.motors_stopped);
  rig.expect_stopped();
}

// Issue 24, item 6: gains of 1e308 made u NaN, and std::clamp lets NaN through to
// std::lround (undefined behaviour): power_a read -9.22e18 and the robot kept turning. A
// command that is not a motor power now ends the run before anything is sent, with the
// motors braked and the reason named. (The configuration and the API refuse such gains
// before a run: control/gain_limits.hpp; here they are set behind the checks' back.)
TEST(RunFailsafe, ACommandThatIsNotAMotorPowerEndsTheRunWithTheMotorsStopped) {
  for (const auto law : {ControlLaw::Compensated, ControlLaw::Paper}) {
    Rig rig;
    ExperimentConfig cfg;
    cfg.law = law;
    cfg.max_cycles = 300;
    cfg.controller.kind = ControllerKind::Pid;
    cfg.controller.spec = "pid";
    cfg.controller.pid = std::array<double, 3>{1e308, 1e308, 1e308};
    std::atomic<int> stop{0};
    const auto report = run_rig(rig, cfg, stop);
    EXPECT_FALSE(report.ok);
    EXPECT_NE(report.failure.find("not a motor power"), std::string::npos) << report.failure;
    EXPECT_EQ(report.refused_outputs, 1u);
    EXPECT_TRUE(report.motors_stopped);
    rig.expect_stopped();
  }
}

// A stop that comes during the set-up (a teacher's stop just after a start) ends the run at
// once, as a stop: the set-up's probe (seven round trips and the compass's set-up) is not
// finished first. Counted in replies, not timed.
TEST(RunFailsafe, AStopDuringTheSetUpEndsItBetweenTwoRoundTrips) {
  Rig rig;
  ExperimentConfig cfg;
  cfg.max_cycles = 300;
  std::atomic<int> stop{SIGINT};  // asked before the set-up's first round trip
  const auto before = rig.client.replies_received();
  const auto report = run_rig(rig, cfg, stop);
  EXPECT_EQ(report.signal, SIGINT);
  EXPECT_TRUE(report.failure.empty()) << report.failure;
  EXPECT_EQ(report.cycles, 0u);
  EXPECT_TRUE(report.motors_stopped);
  EXPECT_LE(rig.client.replies_received() - before, 2u) << "the set-up ran on";
  rig.expect_stopped();
}

TEST(MotorPower, DefinedForEveryInput) {
  EXPECT_EQ(control::to_motor_power(std::nan("")), 0);
  EXPECT_EQ(control::to_motor_power(INFINITY), 100);
  EXPECT_EQ(control::to_motor_power(-INFINITY), -100);
  EXPECT_EQ(control::to_motor_power(1e19), 100);
  EXPECT_EQ(control::to_motor_power(-9.22e18), -100);
  EXPECT_EQ(control::to_motor_power(100.4), 100);
  EXPECT_EQ(control::to_motor_power(-99.6), -100);
  EXPECT_EQ(control::to_motor_power(12.5), 13);
  EXPECT_TRUE(control::is_motor_power(-100.0));
  EXPECT_FALSE(control::is_motor_power(100.0001));
  EXPECT_FALSE(control::is_motor_power(std::nan("")));
}

TEST(RunFailsafe, ASignalStopsTheMotors) {
  Rig rig;
  ExperimentConfig cfg;
  cfg.max_cycles = 0;
  cfg.max_duration_s = 3600;
  std::atomic<int> stop{0};
  const auto report = run_rig(rig, cfg, stop, 5);
  EXPECT_EQ(report.signal, SIGINT);
  EXPECT_TRUE(report.motors_stopped);
  rig.expect_stopped();
}

TEST(RunFailsafe, RepeatedTimeoutsStopTheMotors) {
  sim::FaultPlan f;
  f.delay_spike_rate = 1.0;
  f.delay_spike_ms = 100;
  Rig rig{f, protocol::Milliseconds{20}};
  ExperimentConfig cfg;
  std::atomic<int> stop{0};
  const auto report = run_rig(rig, cfg, stop);
  EXPECT_FALSE(report.ok);
  rig.expect_stopped();  // the command arrived; only its reply was late
}

// A garbled reply (no checksum in the protocol: it shows as a reply that does not decode)
// costs its cycle, as a lost one does; the run goes on, and its end stops the motors.
TEST(RunFailsafe, AGarbledReplyCostsItsCycleNotTheRun) {
  sim::FaultPlan f;
  f.corrupt_rate = 0.05;
  Rig rig{f};
  ExperimentConfig cfg;
  cfg.max_cycles = 200;
  std::atomic<int> stop{0};
  const auto report = run_rig(rig, cfg, stop);
  EXPECT_TRUE(report.ok) << report.failure;
  EXPECT_GT(report.timeouts, 0u);  // lost replies, garbled ones among them
  rig.expect_stopped();
}

// Every reply garbled: the run fails and its end still stops the motors (the commands
// arrive; only their replies are garbled).
TEST(RunFailsafe, GarbledRepliesInARowStopTheMotors) {
  sim::FaultPlan f;
  f.corrupt_rate = 1.0;
  Rig rig{f};
  ExperimentConfig cfg;
  std::atomic<int> stop{0};
  const auto report = run_rig(rig, cfg, stop);
  EXPECT_FALSE(report.ok);
  rig.expect_stopped();
}

}  // namespace
}  // namespace nxtloop::daemon

namespace nxtloop::daemon {
namespace {

// The telemetry writer sleeps until the cycle wakes it: once per TelemetryWriter::kWakeRows
// rows or wake_interval() of the rows' time, never per row, less often at lower rates, and
// every row is kept.
TEST(TelemetryWriter, WakesOnceABatchAndLosesNoRow) {
  struct Case {
    double rate, interval, most_per_row;
  };
  // By default (0.25 s): every 64 rows at 1 kHz, every 25 at 100 Hz, every 5 at 20 Hz; a
  // dashboard watching (0.05 s): every row at 20 Hz; nobody watching the service (1 s):
  // every 20 rows; at 1 Hz every row.
  constexpr double kDefault = TelemetryWriter::kDefaultWakeSeconds;
  for (const Case c : {Case{1000, kDefault, 1.0 / TelemetryWriter::kWakeRows}, Case{100, kDefault, 1.0 / 25},
                       Case{20, kDefault, 1.0 / 5}, Case{20, 0.05, 1.0}, Case{20, 1.0, 1.0 / 20}, Case{1, 0.25, 1.0}}) {
    auto writer = TelemetryWriter::open("", {}, true);
    ASSERT_TRUE(writer.ok());
    (*writer)->set_wake_interval(c.interval);
    constexpr int kRows = 3000;  // about three rings' worth
    for (int i = 0; i < kRows; ++i) {
      TelemetryRow row;
      row.cycle = static_cast<std::uint64_t>(i);
      row.t_s = i / c.rate;
      (*writer)->push(row);
      if (i % 50 == 0) std::this_thread::sleep_for(std::chrono::milliseconds{1});  // let it sleep now and then
    }
    const auto& rows = (*writer)->finish();
    ASSERT_EQ(rows.size(), static_cast<std::size_t>(kRows));
    for (int i = 0; i < kRows; ++i) EXPECT_EQ(rows[static_cast<std::size_t>(i)].cycle, static_cast<std::uint64_t>(i));
    // The writer may also find rows without being woken (it had not slept yet), so the
    // wake-ups that found rows are at most the cycle's wakes plus the test's pauses.
    const double per_row = static_cast<double>((*writer)->wakeups()) / kRows;
    EXPECT_LE(per_row, c.most_per_row + 1.0 / 50) << c.rate << " Hz, every " << c.interval << " s";
  }
}

// A writer that cannot keep up (a stalled disk: here, a progress callback that sleeps)
// fills the ring; the cycle then waits rather than dropping a row.
TEST(TelemetryWriter, AFullRingWaitsAndDropsNothing) {
  std::atomic<int> seen{0};
  auto writer = TelemetryWriter::open("", [&](const TelemetryRow&) {
    if (seen.fetch_add(1) == 0) std::this_thread::sleep_for(std::chrono::milliseconds{200});
  }, true);
  ASSERT_TRUE(writer.ok());
  constexpr int kRows = static_cast<int>(TelemetryRing::kCapacity) * 3;
  for (int i = 0; i < kRows; ++i) {
    TelemetryRow row;
    row.cycle = static_cast<std::uint64_t>(i);
    row.t_s = i / 100.0;
    (*writer)->push(row);
  }
  const auto& rows = (*writer)->finish();
  ASSERT_EQ(rows.size(), static_cast<std::size_t>(kRows));
  for (int i = 0; i < kRows; ++i) ASSERT_EQ(rows[static_cast<std::size_t>(i)].cycle, static_cast<std::uint64_t>(i));
  EXPECT_EQ(seen.load(), kRows);
}

}  // namespace
}  // namespace nxtloop::daemon
