// SPDX-License-Identifier: GPL-3.0-or-later
// One experiment on one robot, cycle by cycle: read (as few replies as the protocol
// allows), compute (control/), write (motor powers without reply). The brick client and the
// control laws meet here and nowhere else.
//
//   orientation: 1 reply a cycle: the LSREAD of a compass transaction started (LSWRITE,
//                no reply) at the end of the previous cycle; if its bytes are not in yet,
//                the cycle uses the previous reading (a stale sample) and never pays a
//                second round trip.
//   path:        1 reply (both motors' counters in one READ IO MAP), 2 with the compass
//                (its LSREAD pipelined behind).
//
// SETOUTPUTSTATE and LSWRITE go without reply; KEEPALIVE goes without reply every few
// seconds. Nothing here allocates once set up.
//
// With the brick helper (mode helper, or auto on a Bluetooth stream; protocol/helper/
// CONTRACT.md) the brick samples both counts and the compass itself:
//   stream:  0 replies a cycle: the cycle waits for the helper's next sample frame (the
//            brick paces the loop), computes, and sends the motor command without reply;
//   mailbox: (USB, where the brick cannot push) 1 reply a cycle: MESSAGEREAD of the
//            newest sample, compass included, at the host's own rate.
// The helper stops the motors itself when commands stop coming (its watchdog).
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <functional>
#include <atomic>
#include <optional>
#include <utility>
#include <string>
#include <vector>

#include "control/odometry.hpp"
#include "control/orientation_law.hpp"
#include "control/path_tracker.hpp"
#include "daemon/loop/controller_choice.hpp"
#include "daemon/loop/telemetry.hpp"
#include "protocol/brick_client.hpp"
#include "protocol/helper_client.hpp"
#include "protocol/hitechnic_compass.hpp"

namespace nxtloop::daemon {

enum class ExperimentKind { Orientation, Path };
enum class ControlLaw { Paper, Compensated };
enum class HeadingSource { Odometry, Compass, Fused };
// How a cycle reaches the brick: direct commands only, the brick helper, or the helper
// where the link lets the brick push (a Bluetooth stream) and it can be installed.
enum class LinkMode { Auto, Direct, Helper };

struct ExperimentConfig {
  ExperimentKind kind = ExperimentKind::Orientation;
  double target_deg = 90.0;
  std::vector<Eigen::Vector2d> waypoints{{1.0, 1.0}};
  control::OrientationParams orientation;
  control::PathParams path;
  HeadingSource heading_source = HeadingSource::Odometry;
  double fusion_weight = 0.05;
  double rate_hz = 100.0;  // the cycle rate; with rate_auto, the highest the probed link sustains
  // Probe the link at set-up and run at the highest rate it sustains with margin, at most
  // rate_hz_cap ("--rate auto", rate_hz = "auto"); false: run at rate_hz as asked.
  bool rate_auto = true;
  double rate_hz_cap = 100.0;
  // Which control law: the paper's (a per-sample rate, no delay compensation) or the one
  // that holds under delay at any rate (control/README.md).
  ControlLaw law = ControlLaw::Compensated;
  // The gains in `orientation.fuzzy` / `path.fuzzy` were given (--gains, gains = [...], the
  // API), in the law's own units: per sample for the paper's law, per degree a second for
  // the compensated one. Not given: each law's defaults (control/README.md section 6).
  bool gains_given = false;
  // The controller both laws call (daemon/loop/controller_choice.hpp): the fuzzy PD with the
  // gains above, the PID, or a fuzzy system from a file.
  ControllerChoice controller;
  std::uint64_t max_cycles = 300;  // 0: no limit
  double max_duration_s = 0.0;     // 0: no limit
  control::RobotGeometry geometry;
  std::uint8_t left_port = protocol::kPortA;
  std::uint8_t right_port = protocol::kPortB;
  std::uint8_t compass_port = 0;
  double keepalive_every_s = 5.0;
  int max_consecutive_timeouts = 3;
  bool record_lateness = true;  // every cycle's lateness in the run's report (a service keeps none)
  LinkMode mode = LinkMode::Auto;
  // The helper's .rxe, to upload when the brick lacks it (empty: not available, and
  // helper_unavailable says why).
  std::vector<std::uint8_t> helper_rxe;
  std::string helper_unavailable;
  double helper_watchdog_ms = protocol::helper::kDefaultWatchdogMs;
  // A run stopped by this signal keeps the helper running for the next one (nxtloopd's
  // restart with new settings): no STOPPROGRAM, which would close a Bluetooth stream.
  int keep_helper_on_signal = 0;

  double period_s() const { return 1.0 / rate_hz; }
  bool uses_compass() const {
    return kind == ExperimentKind::Orientation || heading_source != HeadingSource::Odometry;
  }
};

// What the link costs, measured at set-up, and the rate chosen from it.
struct LinkProbe {
  bool measured = false;
  int round_trips = 0;
  double rtt_mean_ms = 0.0;  // back-to-back round trips (KEEPALIVE): reply and turnaround
  double rtt_max_ms = 0.0;
  double rtt_min_ms = 0.0;   // with the helper: a round trip after an idle pause (no turnaround)
  double compass_ms = 0.0;   // LSWRITE to the first LSREAD with the bytes (polled: an upper bound)
  double one_way_s = 0.0;    // half a round trip: when a command takes effect after it is sent
  double replies_per_cycle = 0.0;
  double cycle_ms = 0.0;        // what a cycle costs: its replies and the compass's bus time
  double sustainable_hz = 0.0;  // 1 / (cycle_ms * kRateMargin)
};
inline constexpr double kRateMargin = 1.25;
// A 2-byte HiTechnic read on the bus: about 5-7 ms (c_lowspeed.c, d_lowspeed.c;
// protocol/README.md section 4).
inline constexpr double kCompassBusSeconds = 0.007;

class Experiment {
 public:
  Experiment(protocol::BrickClient& client, protocol::Clock& clock, ExperimentConfig config);

  // Sets the compass up and identifies it (when the experiment uses it), checks the link,
  // and starts the first compass transaction. A stop asked meanwhile (set_stop_flag) ends it
  // between two round trips, not after the whole sequence.
  Result<void> set_up();
  void set_stop_flag(const std::atomic<int>* flag) noexcept { stop_flag_ = flag; }
  // One cycle; fills row (cycle, t_s and late_ms are the caller's).
  Result<void> cycle(std::uint64_t k, TelemetryRow& row);
  // The failsafe: every port to power 0 with brake, confirmed by a reply. With the helper,
  // its stop first, and then its end unless `end_helper` is false (it is then reused).
  Result<void> stop_motors(bool end_helper = true);
  bool finished() const noexcept { return finished_; }
  // The configuration; after set_up its rate_hz is the rate in use (chosen, with rate_auto).
  const ExperimentConfig& config() const noexcept { return config_; }
  // The cycle's times are seconds since this point (the loop's start).
  void set_time_origin(protocol::Clock::time_point t) noexcept { origin_ = t; }
  const LinkProbe& probe() const noexcept { return probe_; }
  // Set when the rate asked for is above what the link sustains: one line to print.
  const std::string& rate_warning() const noexcept { return rate_warning_; }
  // The controller's answers that were not a number, used as 0 (a fuzzy system's file with
  // no rule firing outside its ranges and `default: nan`).
  std::uint64_t controller_not_a_number() const noexcept {
    return orientation_.controller().get().not_a_number() + tracker_.controller().get().not_a_number();
  }
  // Cycles that had no new compass reading and used the previous one.
  std::uint64_t stale_samples() const noexcept { return stale_samples_; }
  // Commands that were not a motor power (control/motor_power.hpp): each ends the run.
  std::uint64_t refused_outputs() const noexcept { return refused_outputs_; }
  // The last such command's left and right powers.
  std::pair<double, double> refused_powers() const noexcept { return refused_powers_; }
  // The battery's voltage read at set-up, millivolts (0: not read).
  int battery_mv() const noexcept { return battery_mv_; }
  // Whether the helper runs the brick's side.
  bool helper_active() const noexcept { return helper_active_; }
  // True when the brick paces the loop (the helper over a stream): the loop does not sleep
  // to deadlines, each cycle waits for the next sample.
  bool paced_by_brick() const noexcept { return helper_active_ && transport_ == protocol::helper::Transport::Stream; }
  // One line: the mode in use and why ("helper over the Bluetooth stream, ..." or "direct:
  // ... (fell back from auto)").
  const std::string& mode_note() const noexcept { return mode_note_; }
  // Helper samples the loop never saw: lost on the stream (seq gaps), or skipped: older ones
  // when several waited, or (mailbox) replaced on the brick before the host read them.
  std::uint64_t helper_samples_lost() const noexcept { return samples_lost_; }
  std::uint64_t helper_samples_skipped() const noexcept { return samples_skipped_; }
  // Samples whose flags said the helper's watchdog had stopped the motors.
  std::uint64_t watchdog_samples() const noexcept { return watchdog_samples_; }

 private:
  Result<void> orientation_cycle(TelemetryRow& row);
  Result<void> path_cycle(TelemetryRow& row);
  Result<void> drive(double left, double right);
  // Ok if both are motor powers; else the error that ends the run (counted).
  Result<void> check_powers(double left, double right);
  // The orientation law on the newest heading, its command taking effect at effect_s (the
  // loop's clock; the paper's law ignores it): fills the row's law columns.
  control::OrientationOutput orientation_law(double effect_s, TelemetryRow& row);
  // The path law on the odometry's pose: fills the row, answers the left and right powers.
  std::pair<double, double> path_law(TelemetryRow& row);
  // A fresh compass reading into the odometry's heading (compass, or fused).
  void fuse_compass();
  // The helper: set-up (install, start, handshake) and one cycle.
  Result<void> set_up_helper();
  Result<void> helper_cycle(TelemetryRow& row);
  void take_sample(const protocol::helper::Sample& s, protocol::Clock::time_point arrived, TelemetryRow& row,
                   std::uint32_t skipped = 0);

  protocol::BrickClient& client_;
  protocol::Clock& clock_;
  ExperimentConfig config_;
  protocol::HiTechnicCompass compass_;
  control::OrientationLaw<control::AnyController> orientation_;
  control::PathTracker<control::AnyController> tracker_;
  control::Odometry odometry_;
  control::HeadingFusion fusion_;
  control::CompassFrame frame_;
  std::uint64_t keepalive_every_ = 500;
  // A compass transaction was started (LSWRITE) and its bytes not yet read. False after a
  // failed cycle: the next cycle starts a new transaction rather than poll for bytes that
  // a lost reply may already have taken.
  bool compass_in_flight_ = false;
  protocol::Clock::time_point compass_requested_at_{};
  double heading_deg_ = 0.0;                // the newest compass reading
  protocol::Clock::time_point heading_at_{};  // and about when the brick took it
  std::uint64_t stale_samples_ = 0;
  std::uint64_t refused_outputs_ = 0;
  const std::atomic<int>* stop_flag_ = nullptr;
  bool stop_asked() const noexcept { return stop_flag_ != nullptr && stop_flag_->load() != 0; }
  Result<void> unless_stopped() const;  // an error once a stop is asked
  std::pair<double, double> refused_powers_{0.0, 0.0};
  protocol::Clock::time_point origin_{};
  LinkProbe probe_;
  struct CompassRead {
    bool fresh = false;
  };
  std::string rate_warning_;
  Result<void> ensure_compass_request();
  Result<void> try_set_up();
  Result<void> probe_link();
  Result<void> measure_round_trips(bool idle_round_trip = false);
  bool rtt_measured_ = false;
  void build_laws();
  Result<CompassRead> take_compass_reading(const Result<protocol::LsData>& reply);
  double seconds(protocol::Clock::time_point t) const noexcept;
  bool finished_ = false;
  int battery_mv_ = 0;
  // The helper.
  protocol::HelperClient helper_;
  bool helper_active_ = false;
  bool helper_answered_ = false;  // started and answered its hello: stop_motors ends it
  protocol::helper::Transport transport_ = protocol::helper::Transport::Stream;
  std::string mode_note_;
  bool have_sample_ = false;
  protocol::helper::Sample last_sample_{};
  double clock_offset_ms_ = 0.0;  // host ms - brick ms, smallest seen, less the shortest one-way delay
  bool offset_known_ = false;
  double min_one_way_ms_ = 0.0;
  std::uint64_t samples_lost_ = 0;
  std::uint64_t samples_skipped_ = 0;
  std::uint64_t watchdog_samples_ = 0;
};

// The fuzzy PD's parameters the experiment's law uses: the configuration's, or, under the
// compensated law with no gains given, that law's defaults (control/README.md section 6).
control::FuzzyPdParams law_fuzzy_params(const ExperimentConfig& config, ExperimentKind kind);

// "orientation" / "path"; "odometry" / "compass" / "fused"; "paper" / "compensated".
std::optional<ExperimentKind> parse_experiment(std::string_view s);
std::optional<HeadingSource> parse_heading_source(std::string_view s);
std::optional<ControlLaw> parse_control_law(std::string_view s);
// "auto" / "direct" / "helper".
std::optional<LinkMode> parse_link_mode(std::string_view s);
const char* link_mode_name(LinkMode m);
// "X,Y;X,Y;..." in metres.
Result<std::vector<Eigen::Vector2d>, std::string> parse_waypoints(std::string_view s);

}  // namespace nxtloop::daemon
