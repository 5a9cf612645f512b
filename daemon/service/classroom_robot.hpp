// SPDX-License-Identifier: GPL-3.0-or-later
// One robot of the classroom service: its own thread, its own brick, its own experiment,
// and a state machine (documented as ros2_control documents its lifecycle):
//
//   connecting   opening the link to the brick
//   ready        connected, no experiment running (experiment "idle", or waiting for start)
//   running      the fixed-rate loop is on
//   finished     the experiment ended by itself (the last waypoint); motors stopped
//   stopped      stopped by a request; motors stopped
//   faulted      the experiment failed while the brick answers (motors stopped); tried again
//                after 0.5 s, doubling to 8 s while runs keep failing, until a stop
//   reconnecting waiting (with backoff, 0.5 s doubling to 8 s) to open the link again
//
// A lost link (or repeated timeouts) while running goes to reconnecting, then resumes the
// experiment. Every way out of running stops the motors (run_experiment's failsafe).
#pragma once

#include <array>
#include <atomic>
#include <condition_variable>
#include <chrono>
#include <cstdint>
#include <functional>
#include <limits>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "daemon/service/classroom_config.hpp"
#include "daemon/loop/deadline_grid.hpp"
#include "daemon/loop/run_loop.hpp"
#include "daemon/loop/telemetry.hpp"
#include "protocol/fiber_loop.hpp"
#include "sim/fault_plan.hpp"

namespace nxtloop::daemon {

// What the robots of one service share (ServerSettings::robot_loop "fibers"): fiber loops
// (robot_loop_threads, default 1) that run every robot's cycles whose link waits
// cooperatively (the emulated brick, the stream links; not USB, whose robots keep a thread
// each), the robots dealt to them in turn; a grid that puts the deadlines of robots of one
// rate together (daemon/loop/deadline_grid.hpp); and one telemetry drain for all their
// writers. A robot's own thread then only opens its link and waits between runs; during a
// run it sleeps on a futex. A second loop (on a second core) halves the robots a loop holds
// up when it is held up, but doubles the wake-ups, and on the 2-core machine of
// bench/README.md measured worse: one is the default. Made before the robots, destroyed
// after them.
struct RobotRuntime {
  static constexpr unsigned kMaxLoops = 4;
  explicit RobotRuntime(unsigned loops = 1,
                        protocol::Clock::duration phase_budget = protocol::Clock::duration::zero());
  // The loop for the next robot (in turn).
  protocol::FiberLoop& next_loop();
  // Every loop's figures, added.
  protocol::FiberLoop::Stats stats() const;
  std::vector<std::unique_ptr<protocol::FiberLoop>> loops;
  DeadlineGrid grid;
  TelemetryDrain drain;
  std::atomic<unsigned> dealt{0};
};

enum class RobotState { Connecting, Ready, Running, Finished, Stopped, Faulted, Reconnecting };
const char* to_string(RobotState s);

struct RobotMetrics {
  std::atomic<std::uint64_t> cycles{0}, late_cycles{0}, replies{0}, link_errors{0}, reconnects{0};
  // Deadlines the overrun policy skipped; cycles that reused the previous compass reading.
  std::atomic<std::uint64_t> skipped_deadlines{0}, stale_samples{0};
  // Replies lost or garbled (each costing its cycle); runs that failed with the brick answering.
  std::atomic<std::uint64_t> lost_replies{0}, faulted_runs{0};
  // Commands that were not a motor power (not finite, or outside -100..100): each faulted its run.
  std::atomic<std::uint64_t> refused_outputs{0};
  // Lateness histogram: protocol::kLatenessBucketsMs, then +Inf.
  std::atomic<std::uint64_t> buckets[protocol::kLatenessBucketsMs.size() + 1]{};
  std::atomic<double> lateness_sum_ms{0.0};
  // The telemetry file: times it stopped (full disk, log_dir gone), rows it never got,
  // and whether it is being written now.
  std::atomic<std::uint64_t> csv_errors{0}, csv_rows_lost{0};
  std::atomic<bool> csv_ok{true};
};

class ClassroomRobot {
 public:
  // runtime: shared with the other robots (outlives this one); nullptr: a thread and a
  // writer thread of its own ("threads").
  ClassroomRobot(RobotSettings settings, std::string log_dir, RobotRuntime* runtime = nullptr);
  ~ClassroomRobot();
  ClassroomRobot(const ClassroomRobot&) = delete;
  ClassroomRobot& operator=(const ClassroomRobot&) = delete;

  void start_thread();
  // Stops the experiment (motors stopped) and the thread; returns when both are done.
  void shut_down();
  // The first half of shut_down: asks, does not wait (a service asks every robot first,
  // then waits for each: their runs end together, not one after another).
  void begin_shut_down();

  // Requests from the API; each changes nothing when it fails.
  void start();
  void stop();
  // stop(), then waits until the run has ended (or the timeout): the state then, and whether
  // the brick confirmed the motors stopped.
  struct Stopped {
    RobotState state;
    bool motors_stopped;
  };
  Stopped stop_and_wait(std::chrono::milliseconds timeout);
  // stop(), and `done` called once the run has ended (at once if none runs), from the
  // robot's thread or this one; nothing waits. A caller that wants a bound keeps its own
  // (HttpApi answers a stop within a second with snapshot_stopped()).
  void stop_then(std::function<void(Stopped)> done);
  // The state now, and whether the last run's stop was confirmed by the brick.
  Stopped snapshot_stopped() const;
  void set_target(double deg);
  void set_waypoints(std::vector<Eigen::Vector2d> w);
  void set_gains(double ge, double gr, double gu);
  // The controller (daemon/loop/controller_choice.hpp), checked by the caller; a running robot
  // restarts with it.
  void set_controller(ControllerChoice controller);

  struct Snapshot {
    std::string name, brick, experiment;
    RobotState state;
    RobotSettings settings;
    std::optional<TelemetryRow> latest;
    std::string last_error;
    std::string csv;
    bool motors_stopped = false;  // the last run's stop was confirmed by the brick
    std::string mode_note;        // the mode the last run used, and why
    std::string csv_error;        // why the run's CSV is not being written now; empty when it is
    int battery_mv = 0;           // read at the last run's set-up (0: not yet)
  };
  Snapshot snapshot() const;
  const std::string& name() const { return settings_.name; }
  RobotMetrics& metrics() { return metrics_; }
  // The emulated brick's fault campaign (emu_fault_gap_s), or nullptr; its clock's origin.
  const sim::FaultCampaign* fault_campaign() const { return campaign_.get(); }
  std::chrono::steady_clock::time_point created() const { return created_; }

  // How fresh the robot's rows are in the API follows who watches: while a telemetry stream
  // (or the MQTT bridge's broker) is open, its rows are handed over 20 times a second (every
  // row, in batches); while the robot was polled (GET /api/robots, the
  // dashboard's once a second) in the last kPolledForSeconds, five; otherwise two
  // (/metrics and the latest row are then up to half a second old). Each refresh is a wake-up of
  // the robot's telemetry writer, or with a RobotRuntime of the one drain thread, which wakes at
  // the shortest interval any of its robots asks for and takes every robot's rows
  // (bench/README.md).
  void add_viewer() { viewers_.fetch_add(1, std::memory_order_relaxed); }
  void remove_viewer() { viewers_.fetch_sub(1, std::memory_order_relaxed); }
  void note_polled() {
    polled_at_ns_.store(std::chrono::steady_clock::now().time_since_epoch().count(), std::memory_order_relaxed);
  }
  static constexpr double kStreamWakeSeconds = 0.05;
  static constexpr double kPolledWakeSeconds = 0.2;
  // Unwatched: twice a second, which is also how much of its CSV a robot can lose when the
  // daemon is killed outright (the writer hands each batch to the kernel).
  static constexpr double kUnwatchedWakeSeconds = 0.5;
  static constexpr double kPolledForSeconds = 2.0;
  // The writer's interval for who watches now (its wake policy: asked after each batch).
  double wake_interval_now() const;

  // The newest row if it is newer than `after_sequence` (never waits); its sequence number
  // and the robot's state with it.
  std::optional<TelemetryRow> row_after(std::uint64_t after_sequence, std::uint64_t& sequence, RobotState& state) const;
  // Every row newer than `after_sequence` still kept (the last kRecentRows), oldest first,
  // into `out` (cleared); `sequence` the newest's number; the rows lost in between (more
  // than kRecentRows since `after_sequence`) are returned as the count.
  static constexpr std::size_t kRecentRows = 128;
  std::uint64_t rows_after(std::uint64_t after_sequence, std::uint64_t& sequence, RobotState& state,
                           std::vector<TelemetryRow>& out) const;

 private:
  void run();
  void restart_if_running();

  RobotSettings settings_;  // guarded by mutex_
  std::string log_dir_;
  RobotRuntime* runtime_ = nullptr;
  protocol::FiberLoop* loop_ = nullptr;  // the runtime's loop this robot's runs go on
  RobotMetrics metrics_;
  mutable std::mutex mutex_;
  mutable std::condition_variable changed_;
  RobotState state_ = RobotState::Connecting;
  std::optional<TelemetryRow> latest_;
  std::uint64_t sequence_ = 0;
  std::array<TelemetryRow, kRecentRows> recent_{};  // row n at recent_[n % kRecentRows]
  std::string last_error_;
  std::string csv_;
  bool motors_stopped_ = false;
  std::string mode_note_;
  std::string csv_error_;
  int battery_mv_ = 0;
  bool want_run_ = false;
  std::uint64_t settings_version_ = 0;  // bumped by every new setting
  bool shutting_down_ = false;
  std::vector<std::function<void(Stopped)>> stop_waiters_;  // guarded by mutex_
  // The waiters to call (outside the lock) now that the robot does not run; mutex_ held.
  std::vector<std::function<void(Stopped)>> take_stop_waiters_locked();
  std::atomic<int> stop_run_{0};
  std::atomic<int> viewers_{0};
  std::atomic<std::int64_t> polled_at_ns_{std::numeric_limits<std::int64_t>::min() / 2};  // steady clock
  std::chrono::steady_clock::time_point created_ = std::chrono::steady_clock::now();
  std::shared_ptr<sim::FaultCampaign> campaign_;
  std::thread thread_;
};

}  // namespace nxtloop::daemon
