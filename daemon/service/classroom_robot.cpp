// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/service/classroom_robot.hpp"

#include <fmt/chrono.h>
#include <fmt/format.h>

#include <algorithm>
#include <csignal>
#include <filesystem>

#include "daemon/loop/brick_connection.hpp"
#include "daemon/loop/run_loop.hpp"
#include "protocol/logging.hpp"

namespace nxtloop::daemon {

const char* to_string(RobotState s) {
  switch (s) {
    case RobotState::Connecting: return "connecting";
    case RobotState::Ready: return "ready";
    case RobotState::Running: return "running";
    case RobotState::Finished: return "finished";
    case RobotState::Stopped: return "stopped";
    case RobotState::Faulted: return "faulted";
    case RobotState::Reconnecting: return "reconnecting";
  }
  return "unknown";
}

RobotRuntime::RobotRuntime(unsigned loops, protocol::Clock::duration phase_budget)
    : grid(protocol::SteadyClock{}.now(), phase_budget) {
  loops = std::clamp(loops, 1u, kMaxLoops);
  for (unsigned i = 0; i < loops; ++i) {
    this->loops.push_back(std::make_unique<protocol::FiberLoop>(fmt::format("nxtloop-robots{}", i)));
  }
}

protocol::FiberLoop& RobotRuntime::next_loop() { return *loops[dealt.fetch_add(1) % loops.size()]; }

protocol::FiberLoop::Stats RobotRuntime::stats() const {
  protocol::FiberLoop::Stats sum;
  for (const auto& l : loops) sum += l->stats();
  return sum;
}

ClassroomRobot::ClassroomRobot(RobotSettings settings, std::string log_dir, RobotRuntime* runtime)
    : settings_(std::move(settings)), log_dir_(std::move(log_dir)), runtime_(runtime),
      loop_(runtime ? &runtime->next_loop() : nullptr) {
  want_run_ = settings_.experiment != RobotExperiment::Idle;
  if (settings_.emu_fault_gap_s > 0 && settings_.brick == "emu") {
    constexpr double kCampaignHours = 24;
    campaign_ = std::make_shared<sim::FaultCampaign>(settings_.seed, protocol::SteadyClock{}.now(),
                                                     settings_.emu_fault_gap_s, kCampaignHours * 3600);
  }
}

ClassroomRobot::~ClassroomRobot() { shut_down(); }

void ClassroomRobot::start_thread() {
  thread_ = std::thread{[this] { run(); }};
}

void ClassroomRobot::begin_shut_down() {
  std::vector<std::function<void(Stopped)>> waiters;
  Stopped now{};
  {
    std::lock_guard lock{mutex_};
    shutting_down_ = true;
    want_run_ = false;
    waiters = take_stop_waiters_locked();
    now = {state_, motors_stopped_};
  }
  stop_run_ = SIGTERM;
  changed_.notify_all();
  for (auto& w : waiters) w(now);
}

std::vector<std::function<void(ClassroomRobot::Stopped)>> ClassroomRobot::take_stop_waiters_locked() {
  if (state_ == RobotState::Running && !shutting_down_) return {};
  return std::exchange(stop_waiters_, {});
}

void ClassroomRobot::stop_then(std::function<void(Stopped)> done) {
  stop();
  Stopped now{};
  {
    std::lock_guard lock{mutex_};
    if (state_ == RobotState::Running && !shutting_down_) {
      stop_waiters_.push_back(std::move(done));
      return;
    }
    now = {state_, motors_stopped_};
  }
  done(now);
}

ClassroomRobot::Stopped ClassroomRobot::snapshot_stopped() const {
  std::lock_guard lock{mutex_};
  return {state_, motors_stopped_};
}

void ClassroomRobot::shut_down() {
  begin_shut_down();
  if (thread_.joinable()) thread_.join();
}

void ClassroomRobot::start() {
  std::lock_guard lock{mutex_};
  want_run_ = true;
  if (settings_.experiment == RobotExperiment::Idle) settings_.experiment = RobotExperiment::Orientation;
  changed_.notify_all();
}

void ClassroomRobot::stop() {
  {
    std::lock_guard lock{mutex_};
    want_run_ = false;
  }
  stop_run_ = SIGINT;
  changed_.notify_all();
}

ClassroomRobot::Stopped ClassroomRobot::stop_and_wait(std::chrono::milliseconds timeout) {
  stop();
  std::unique_lock lock{mutex_};
  // The run's end sets the state (stopped, or reconnecting when the link is gone) and
  // whether the brick confirmed the motors' stop; run() notifies.
  changed_.wait_for(lock, timeout, [&] { return state_ != RobotState::Running || shutting_down_; });
  return {state_, motors_stopped_};
}

void ClassroomRobot::restart_if_running() {
  // New settings take effect at once: the running experiment ends (motors stopped) and
  // starts again with them (a faulted robot waiting to try again tries at once).
  ++settings_version_;
  if (state_ == RobotState::Running) stop_run_ = SIGUSR1;
  changed_.notify_all();
}

void ClassroomRobot::set_target(double deg) {
  std::lock_guard lock{mutex_};
  settings_.config.target_deg = deg;
  settings_.experiment = RobotExperiment::Orientation;
  settings_.config.kind = ExperimentKind::Orientation;
  restart_if_running();
}

void ClassroomRobot::set_waypoints(std::vector<Eigen::Vector2d> w) {
  std::lock_guard lock{mutex_};
  settings_.config.waypoints = std::move(w);
  settings_.experiment = RobotExperiment::Path;
  settings_.config.kind = ExperimentKind::Path;
  restart_if_running();
}

void ClassroomRobot::set_gains(double ge, double gr, double gu) {
  std::lock_guard lock{mutex_};
  for (auto* f : {&settings_.config.orientation.fuzzy, &settings_.config.path.fuzzy}) f->Ge = ge, f->Gr = gr, f->Gu = gu;
  settings_.config.gains_given = true;
  restart_if_running();
}

void ClassroomRobot::set_controller(ControllerChoice controller) {
  std::lock_guard lock{mutex_};
  settings_.config.controller = std::move(controller);
  restart_if_running();
}

ClassroomRobot::Snapshot ClassroomRobot::snapshot() const {
  std::lock_guard lock{mutex_};
  const char* experiment = settings_.experiment == RobotExperiment::Idle          ? "idle"
                           : settings_.experiment == RobotExperiment::Orientation ? "orientation"
                                                                                  : "path";
  return {settings_.name, settings_.brick, experiment, state_, settings_, latest_, last_error_, csv_, motors_stopped_,
          mode_note_, csv_error_, battery_mv_};
}

double ClassroomRobot::wake_interval_now() const {
  if (viewers_.load(std::memory_order_relaxed) > 0) return kStreamWakeSeconds;
  const auto since = std::chrono::steady_clock::now().time_since_epoch().count() -
                     polled_at_ns_.load(std::memory_order_relaxed);
  const auto window = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(kPolledForSeconds));
  return since < window.count() ? kPolledWakeSeconds : kUnwatchedWakeSeconds;
}

std::optional<TelemetryRow> ClassroomRobot::row_after(std::uint64_t after, std::uint64_t& sequence,
                                                      RobotState& state) const {
  std::lock_guard lock{mutex_};
  state = state_;
  if (sequence_ <= after) return std::nullopt;
  sequence = sequence_;
  return latest_;
}

std::uint64_t ClassroomRobot::rows_after(std::uint64_t after, std::uint64_t& sequence, RobotState& state,
                                         std::vector<TelemetryRow>& out) const {
  out.clear();
  std::lock_guard lock{mutex_};
  state = state_;
  sequence = std::max(after, sequence_);
  if (sequence_ <= after) return 0;
  const std::uint64_t first = sequence_ - after > kRecentRows ? sequence_ - kRecentRows + 1 : after + 1;
  for (std::uint64_t n = first; n <= sequence_; ++n) out.push_back(recent_[n % kRecentRows]);
  return first - after - 1;
}

void ClassroomRobot::run() {
  auto log = logging::get("daemon.robot");
  protocol::SteadyClock clock;
  auto backoff = std::chrono::milliseconds{500};
  for (;;) {
    RobotSettings s;
    {
      std::lock_guard lock{mutex_};
      if (shutting_down_) return;
      s = settings_;
      if (state_ != RobotState::Reconnecting) state_ = RobotState::Connecting;
    }
    changed_.notify_all();
    auto spec = protocol::parse_brick_spec(s.brick);
    sim::InProcessBrickOptions emu;
    emu.seed = s.seed;
    emu.robot.name = s.name.substr(0, 15);
    emu.robot.compass.initial_heading_deg = s.emu_heading_deg;
    if (auto l = sim::parse_link_latency(s.emu_latency)) emu.latency = *l;
    // The fault drops the first link only: the brick that comes back is sound.
    if (metrics_.reconnects == 0) emu.faults.drop_after_telegrams = s.emu_drop_after_telegrams;
    emu.faults.campaign = campaign_;
    auto connection = connect_brick(*spec, clock, emu);
    if (!connection) {
      std::unique_lock lock{mutex_};
      state_ = RobotState::Reconnecting;
      last_error_ = connection.error().message();
      ++metrics_.link_errors;
      changed_.wait_for(lock, backoff, [&] { return shutting_down_; });
      backoff = std::min(backoff * 2, std::chrono::milliseconds{8000});
      continue;
    }
    const auto connected_at = std::chrono::steady_clock::now();
    auto fault_backoff = std::chrono::milliseconds{250};  // doubled before its first use
    protocol::BrickClient client{connection->link(), protocol::ClientOptions{protocol::Milliseconds{1000}, &clock}};
    bool link_lost = false;
    while (!link_lost) {
      {
        std::unique_lock lock{mutex_};
        if (state_ == RobotState::Running && !want_run_) {
          // Still running only after a run ended for new settings (SIGUSR1): a stop that came
          // between that run and the next finds the motors stopped by the first one.
          state_ = RobotState::Stopped;
        } else if (state_ != RobotState::Finished && state_ != RobotState::Stopped && state_ != RobotState::Faulted) {
          state_ = RobotState::Ready;
        }
        changed_.notify_all();
        if (auto waiters = take_stop_waiters_locked(); !waiters.empty()) {
          // A stop that came as a run ended for new settings: answered now it does not run.
          const Stopped now{state_, motors_stopped_};
          lock.unlock();
          for (auto& w : waiters) w(now);
          lock.lock();
        }
        changed_.wait(lock, [&] { return want_run_ || shutting_down_; });
        if (shutting_down_) return;
        s = settings_;
        state_ = RobotState::Running;
        motors_stopped_ = false;
        stop_run_ = 0;
        csv_error_.clear();
        metrics_.csv_ok = true;
      }
      changed_.notify_all();
      // The run's file, named for the robot and the second; a second run in the same second
      // (new settings, a retry) gets -2, -3, ... rather than the first one's file. The folder
      // and the names are looked at without the lock (the API's threads take it).
      std::error_code ec;  // a log_dir that cannot be made: the writer says so, and tries again
      std::filesystem::create_directories(log_dir_, ec);
      const auto stem = fmt::format("{}/{}-{:%Y%m%dT%H%M%S}", log_dir_, s.name, fmt::localtime(std::time(nullptr)));
      std::string csv = stem + ".csv";
      for (int n = 2; std::filesystem::exists(csv, ec) && n < 1000; ++n) csv = fmt::format("{}-{}.csv", stem, n);
      {
        std::lock_guard lock{mutex_};
        csv_ = csv;
      }
      auto writer = TelemetryWriter::open(csv, [this](const TelemetryRow& row) {
        ++metrics_.cycles;
        metrics_.replies += row.replies;
        metrics_.skipped_deadlines += row.skipped;
        if (row.fresh == 0) ++metrics_.stale_samples;
        if (row.lost_reply) ++metrics_.lost_replies;
        ++metrics_.buckets[protocol::lateness_bucket(row.late_ms)];
        metrics_.lateness_sum_ms = metrics_.lateness_sum_ms + row.late_ms;
        std::lock_guard lock{mutex_};
        // Late as run_experiment counts it (its report has the count only when the run
        // ends: /metrics counts as rows come); the rate in use is set before the first row.
        if (is_late_cycle(row.late_ms, settings_.config.period_s())) ++metrics_.late_cycles;
        latest_ = row;
        ++sequence_;
        recent_[sequence_ % kRecentRows] = row;
        changed_.notify_all();
      }, /*keep_rows=*/false, [this] { return wake_interval_now(); }, [this](bool ok, const std::string& message) {
        // The CSV stopped (full disk, log_dir gone) or resumed: control goes on either way.
        if (!ok) ++metrics_.csv_errors;
        metrics_.csv_ok = ok;
        std::lock_guard lock{mutex_};
        csv_error_ = ok ? std::string{} : message;
        last_error_ = ok ? "telemetry: " + message : "telemetry stopped: " + message;
        logging::get("daemon.robot")->warn("{}: {}", settings_.name, last_error_);
      }, runtime_ ? &runtime_->drain : nullptr);
      if (!writer) {
        std::vector<std::function<void(Stopped)>> waiters;
        Stopped now{};
        {
          std::lock_guard lock{mutex_};
          state_ = RobotState::Faulted;
          last_error_ = writer.error();
          want_run_ = false;
          waiters = take_stop_waiters_locked();
          now = {state_, motors_stopped_};
        }
        for (auto& w : waiters) w(now);
        continue;
      }
      // New settings restart the run with SIGUSR1: the helper stays running for the next one
      // (ending it would close a Bluetooth stream, experiment.hpp).
      auto config = s.config;
      config.keep_helper_on_signal = SIGUSR1;
      const auto run_began = std::chrono::steady_clock::now();
      Experiment experiment{client, clock, config};
      const auto on_ready = [this](const Experiment& e) {
        // The API shows the rate in use: with rate_hz = "auto", the one the probe chose.
        std::lock_guard lock{mutex_};
        settings_.config.rate_hz = e.config().rate_hz;
        mode_note_ = e.mode_note();
        battery_mv_ = e.battery_mv();
        if (!e.rate_warning().empty()) last_error_ = "warning: " + e.rate_warning();
      };
      // On the shared fiber loop when the link waits as a fiber can (this thread then sleeps
      // until the run ends), here otherwise.
      RunReport report;
      const auto run = [&] {
        report = run_experiment(experiment, clock, **writer, stop_run_, on_ready, runtime_ ? &runtime_->grid : nullptr);
      };
      if (runtime_ && connection->link().waits_cooperatively()) {
        loop_->run(run, s.name);  // an overflow of its stack then names the robot
      } else {
        run();
      }
      // The run's end is published before the CSV is drained and synced (a slow disk must
      // not hold a stop's answer), and without the lock while the writer finishes (its
      // thread takes the lock for each row).
      std::vector<std::function<void(Stopped)>> waiters;
      Stopped ended{};
      {
        std::lock_guard lock{mutex_};
        motors_stopped_ = report.motors_stopped;
        metrics_.refused_outputs += report.refused_outputs;
        if (report.signal == SIGUSR1) {
          // new settings: run again at once, still running
        } else if (report.signal != 0) {
          state_ = RobotState::Stopped;
          want_run_ = false;
        } else if (report.ok) {
          state_ = RobotState::Finished;
          want_run_ = false;
        } else if (report.refused_outputs > 0 && report.motors_stopped) {
          // The controller commanded what is not a motor power: running it again would do it
          // again. Faulted until someone changes the controller or the gains and starts it.
          last_error_ = report.failure;
          ++metrics_.faulted_runs;
          state_ = RobotState::Faulted;
          want_run_ = false;
        } else {
          last_error_ = report.failure;
          ++metrics_.link_errors;
          // A link that answers no more: open it again and resume.
          link_lost = !report.motors_stopped;
          state_ = link_lost ? RobotState::Reconnecting : RobotState::Faulted;
        }
        waiters = take_stop_waiters_locked();
        ended = {state_, motors_stopped_};
      }
      changed_.notify_all();
      for (auto& w : waiters) w(ended);
      (*writer)->finish();
      metrics_.csv_rows_lost += (*writer)->csv_counters().rows_lost;
      if (report.signal != 0 || report.ok) continue;
      if (report.refused_outputs > 0 && report.motors_stopped) {
        log->warn("{}: {}", s.name, report.failure);
        continue;  // not tried again (above)
      }
      log->warn("{}: {}", s.name, report.failure);
      std::unique_lock lock{mutex_};
      if (link_lost) {
        ++metrics_.reconnects;
        // A link that dies soon after it was opened is not opened again at once: the
        // backoff goes on doubling (a brick that accepts and then drops every connection
        // must not be hammered); one that lived a while is opened again at once.
        if (std::chrono::steady_clock::now() - connected_at < std::chrono::seconds{10}) {
          changed_.wait_for(lock, backoff, [&] { return shutting_down_; });
          backoff = std::min(backoff * 2, std::chrono::milliseconds{8000});
        } else {
          backoff = std::chrono::milliseconds{500};
        }
      } else {
        // The brick answers (its motors stopped) but the run failed: faulted for a while,
        // then the experiment is tried again (0.5 s doubling to 8 s while runs keep failing
        // within a minute), at once on new settings, not after a stop.
        ++metrics_.faulted_runs;
        const auto ran = std::chrono::steady_clock::now() - run_began;
        fault_backoff = ran > std::chrono::minutes{1} ? std::chrono::milliseconds{500}
                                                      : std::min(fault_backoff * 2, std::chrono::milliseconds{8000});
        const auto version = settings_version_;
        changed_.wait_for(lock, fault_backoff,
                          [&] { return shutting_down_ || !want_run_ || settings_version_ != version; });
        if (!want_run_ && !shutting_down_) state_ = RobotState::Stopped;
      }
    }
  }
}

}  // namespace nxtloop::daemon
