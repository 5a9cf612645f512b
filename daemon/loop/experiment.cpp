// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/loop/experiment.hpp"

#include "control/motor_power.hpp"

#include <fmt/format.h>

#include <charconv>
#include <cmath>
#include <tuple>

namespace nxtloop::daemon {
namespace helper = protocol::helper;

using namespace protocol;

namespace {

// Runs `sends` (telegrams without reply) with the link held, so that they leave in one
// write on a Bluetooth stream: the firmware takes one length-prefixed message from its
// receive ring per 1-ms pass and leaves the rest for the next (d_bt.r BTReceivedData,
// c_comm.c cCommCtrl), so they all run, in order. USB sends each as its own transfer.
template <class Sends>
Result<void> send_held(BrickClient& client, Sends&& sends) {
  client.hold();
  Result<void> r = sends();
  auto released = client.release();
  if (!r) return r.error();
  return released;
}

// The law's controller: the fuzzy PD with the law's gains, the PID (its gains, or the fuzzy
// PD's linear equivalent; clamped where the law clamps), or a clone of the loaded file.
control::AnyController make_controller(const ControllerChoice& c, const control::FuzzyPdParams& fuzzy,
                                       double out_limit) {
  switch (c.kind) {
    case ControllerKind::Pid: {
      auto pid = control::linear_equivalent(fuzzy, out_limit);
      if (c.pid) pid.kp = (*c.pid)[0], pid.ki = (*c.pid)[1], pid.kd = (*c.pid)[2];
      return control::AnyController{std::make_unique<control::PidController>(pid)};
    }
    case ControllerKind::Fll:
    case ControllerKind::Fis:
      if (c.file) return control::AnyController{c.file->clone()};
      break;
    case ControllerKind::FuzzyPd: break;
  }
  return control::AnyController{std::make_unique<control::FuzzyPdController>(fuzzy)};
}

}  // namespace

Experiment::Experiment(BrickClient& client, Clock& clock, ExperimentConfig config)
    : client_(client),
      clock_(clock),
      config_(std::move(config)),
      compass_(client, clock, [&] {
        CompassOptions o;
        o.port = config_.compass_port;
        return o;
      }()),
      odometry_(config_.geometry, control::OdometryIntegration::Midpoint),
      fusion_(config_.fusion_weight),
      helper_(client, clock) {
  build_laws();
}

control::FuzzyPdParams law_fuzzy_params(const ExperimentConfig& c, ExperimentKind kind) {
  auto f = kind == ExperimentKind::Orientation ? c.orientation.fuzzy : c.path.fuzzy;
  if (c.law == ControlLaw::Compensated && !c.gains_given) {
    if (kind == ExperimentKind::Orientation) {
      const auto d = control::compensated_orientation_params().fuzzy;
      f.Ge = d.Ge, f.Gr = d.Gr, f.Gu = d.Gu;
    } else {
      // The path law keeps the paper's gains, its rate gain converted from per sample at
      // 100 Hz to per second (Gr_s = Gr * 0.01 s).
      f.Gr = control::rate_gain_per_second(f.Gr, 0.01);
    }
  }
  return f;
}

void Experiment::build_laws() {
  auto o = config_.orientation;
  auto p = config_.path;
  o.period_s = p.period_s = config_.period_s();
  o.fuzzy = law_fuzzy_params(config_, ExperimentKind::Orientation);
  p.fuzzy = law_fuzzy_params(config_, ExperimentKind::Path);
  if (config_.law == ControlLaw::Compensated) {
    // Rates per second from the samples' own times (control/README.md section 6).
    o.rate_unit = p.rate_unit = control::RateUnit::PerSecond;
  }
  orientation_ = control::OrientationLaw<control::AnyController>(o, make_controller(config_.controller, o.fuzzy, o.p_max));
  tracker_ = control::PathTracker<control::AnyController>(p, make_controller(config_.controller, p.fuzzy, p.fuzzy.L));
  orientation_.set_target(config_.target_deg);
  tracker_.set_waypoints(config_.waypoints);
  keepalive_every_ = std::max<std::uint64_t>(1, static_cast<std::uint64_t>(config_.keepalive_every_s * config_.rate_hz));
}

Result<void> Experiment::set_up() {
  // A reply lost on the link (a timeout) during set-up is retried: the whole sequence again,
  // since each step is harmless to repeat. Anything else ends the set-up.
  constexpr int kAttempts = 3;
  for (int attempt = 1;; ++attempt) {
    auto r = try_set_up();
    if (r || r.error().code != Errc::Timeout || attempt == kAttempts || stop_asked()) return r;
    client_.abandon_pending();
  }
}

Result<void> Experiment::unless_stopped() const {
  if (stop_asked()) return make_error(Errc::InvalidArgument, "a stop came during the set-up");
  return {};
}

Result<void> Experiment::try_set_up() {
  // A stop is looked at between the set-up's steps (a step is a round trip or two): a
  // teacher's stop just after a start waits for one, not for the whole set-up.
  if (auto s = unless_stopped(); !s) return s;
  if (auto k = client_.keep_alive(); !k) return k.error();
  // The battery, once a run, at set-up (one round trip, not on a cycle): GETBATTERYLEVEL,
  // millivolts from the UI module's map (c_cmd.c:697-706, firmware-audit.md row 50).
  if (auto b = client_.get_battery_level(); b) {
    battery_mv_ = b->millivolts;
  } else {
    client_.drain(Milliseconds{100});  // a late reply must not answer the next request
  }
  helper_active_ = false;
  if (auto s = unless_stopped(); !s) return s;
  if (config_.mode != LinkMode::Direct) {
    const bool stream = client_.link().carries_program_frames();
    if (config_.mode == LinkMode::Auto && !stream) {
      mode_note_ = "direct commands: the link cannot carry the helper's frames (USB); --mode helper reads them "
                   "by MESSAGEREAD";
    } else if (config_.helper_rxe.empty()) {
      if (config_.mode == LinkMode::Helper) {
        return make_error(Errc::InvalidArgument, "--mode helper: the brick helper file is not available");
      }
      mode_note_ = fmt::format("direct commands (fell back from auto: {})", config_.helper_unavailable);
    } else if (auto m = measure_round_trips(/*idle_round_trip=*/true); !m) {
      return m.error();
    } else if (auto h = set_up_helper(); !h) {
      if (config_.mode == LinkMode::Helper || helper_answered_ || h.error().code == Errc::Disconnected) {
        return h.error();
      }
      client_.drain(Milliseconds{100});
      mode_note_ = fmt::format("direct commands (fell back from auto: the helper could not be set up: {})",
                               h.error().message());
    }
    if (helper_active_) return probe_link();
  } else {
    mode_note_ = "direct commands (--mode direct)";
  }
  if (config_.uses_compass()) {
    compass_in_flight_ = false;
    if (auto s = unless_stopped(); !s) return s;
    if (auto s = compass_.set_up(); !s) return s.error();
    if (auto s = unless_stopped(); !s) return s;
    if (auto id = compass_.identify(); !id) return id.error();
  }
  if (auto s = unless_stopped(); !s) return s;
  if (auto p = probe_link(); !p) return p.error();
  if (config_.uses_compass()) {
    // From now on a cycle reads the compass once: a reading not ready is used next cycle.
    if (auto r = ensure_compass_request(); !r) return r.error();
  }
  return {};
}

Result<void> Experiment::measure_round_trips(bool idle_round_trip) {
  // Round trips back to back, as a cycle pays them: each includes the brick's turnaround
  // (about 30 ms over Bluetooth) before the next command is taken. The first, which may
  // follow no reply, is left out.
  constexpr int kRoundTrips = 6;
  LinkProbe p;
  double sum = 0.0;
  for (int i = 0; i < kRoundTrips; ++i) {
    if (auto s = unless_stopped(); !s) return s;
    const auto t0 = clock_.now();
    if (auto k = client_.keep_alive(); !k) return k.error();
    const double ms = std::chrono::duration<double, std::milli>(clock_.now() - t0).count();
    if (i == 0) continue;
    sum += ms;
    p.rtt_max_ms = std::max(p.rtt_max_ms, ms);
    ++p.round_trips;
  }
  p.rtt_mean_ms = sum / p.round_trips;
  p.rtt_min_ms = p.rtt_mean_ms;
  if (idle_round_trip) {
    // One more after a pause longer than the Bluetooth turnaround: a round trip that waits
    // for nothing, the link's own delay both ways (for the helper's clock offset).
    clock_.sleep_for(std::chrono::milliseconds{60});
    const auto t0 = clock_.now();
    if (auto k = client_.keep_alive(); !k) return k.error();
    p.rtt_min_ms = std::min(p.rtt_min_ms, std::chrono::duration<double, std::milli>(clock_.now() - t0).count());
  }
  probe_ = p;
  rtt_measured_ = true;
  return {};
}

Result<void> Experiment::probe_link() {
  if (!rtt_measured_) {
    if (auto m = measure_round_trips(); !m) return m.error();
  }
  rtt_measured_ = false;  // a set-up attempt after this one measures again
  LinkProbe p = probe_;
  p.one_way_s = p.rtt_mean_ms / 2000.0;
  if (helper_active_) {
    // The helper samples on the brick: a stream costs no reply a cycle, the mailbox one.
    p.replies_per_cycle = transport_ == helper::Transport::Stream ? 0.0 : 1.0;
    p.cycle_ms = p.replies_per_cycle * p.rtt_mean_ms;
    p.sustainable_hz = p.cycle_ms > 0 ? 1000.0 / (p.cycle_ms * kRateMargin) : 1000.0 / helper::kMinPeriodMs;
    // The shortest one-way delay, for the clock offset (take_sample) and the command's way
    // to the brick: half the round trip that waited for no turnaround (the two directions
    // taken as equal, as NTP takes them).
    min_one_way_ms_ = p.rtt_min_ms / 2.0;
    p.measured = true;
    probe_ = p;
    if (transport_ == helper::Transport::Mailbox) {
      if (config_.rate_auto) {
        config_.rate_hz = std::min(config_.rate_hz_cap, p.sustainable_hz);
      } else if (config_.rate_hz > p.sustainable_hz) {
        rate_warning_ = fmt::format("--rate {:g} Hz is more than this link sustains (about {:.1f} Hz with one "
                                    "MESSAGEREAD a cycle)",
                                    config_.rate_hz, p.sustainable_hz);
      }
    }
    build_laws();
    return {};
  }
  if (config_.uses_compass()) {
    // One heading transaction, timed from its LSWRITE to the bytes: this is also the
    // reading that ties the compass frame to the odometry frame.
    const auto t0 = clock_.now();
    auto h0 = compass_.read_heading();
    if (!h0) return h0.error();
    p.compass_ms = std::chrono::duration<double, std::milli>(clock_.now() - t0).count();
    frame_ = control::CompassFrame{static_cast<double>(*h0), 0.0};
    heading_deg_ = static_cast<double>(*h0);
    heading_at_ = clock_.now();
  }
  // The replies a cycle needs (experiment.hpp): orientation 1; path 1 (both motors' counters
  // in one READ IO MAP), one more with the compass.
  p.replies_per_cycle = config_.kind == ExperimentKind::Orientation ? 1.0 : 1.0 + (config_.uses_compass() ? 1.0 : 0.0);
  p.cycle_ms = p.replies_per_cycle * p.rtt_mean_ms + (config_.uses_compass() ? 1000.0 * kCompassBusSeconds : 0.0);
  p.sustainable_hz = 1000.0 / (p.cycle_ms * kRateMargin);
  p.measured = true;
  probe_ = p;
  if (config_.rate_auto) {
    config_.rate_hz = std::min(config_.rate_hz_cap, p.sustainable_hz);
  } else if (config_.rate_hz > p.sustainable_hz) {
    rate_warning_ = fmt::format(
        "--rate {:g} Hz is more than this link sustains (about {:.1f} Hz: {:.1f} ms a round trip, {:g} a "
        "cycle): cycles will start late and skip deadlines; --rate auto picks a rate that fits",
        config_.rate_hz, p.sustainable_hz, p.rtt_mean_ms, p.replies_per_cycle);
  }
  build_laws();
  return {};
}

Result<void> Experiment::ensure_compass_request() {
  if (compass_in_flight_) return {};
  compass_requested_at_ = clock_.now();
  if (auto r = compass_.request_heading(); !r) return r.error();
  compass_in_flight_ = true;
  return {};
}

double Experiment::seconds(Clock::time_point t) const noexcept {
  return std::chrono::duration<double>(t - origin_).count();
}

Result<void> Experiment::check_powers(double left, double right) {
  if (control::is_motor_power(left) && control::is_motor_power(right)) return {};
  ++refused_outputs_;
  refused_powers_ = {left, right};
  return make_error(Errc::InvalidArgument,
                    "the controller's command is not a motor power (a finite number from -100 to 100): the run is "
                    "stopped and its motors braked; check the controller and its gains");
}

Result<void> Experiment::drive(double left, double right) {
  auto state = [](std::uint8_t port, double power) {
    return SetOutputState{port, control::to_motor_power(power),
                          static_cast<std::uint8_t>(output_mode::kMotorOn | output_mode::kBrake),
                          RegulationMode::Idle, 0, RunState::Running, 0};
  };
  if (auto a = client_.send(state(config_.left_port, left)); !a) return a.error();
  return client_.send(state(config_.right_port, right));
}

Result<void> Experiment::cycle(std::uint64_t k, TelemetryRow& row) {
  const auto before = client_.replies_received();
  auto r = helper_active_ ? helper_cycle(row)
           : config_.kind == ExperimentKind::Orientation ? orientation_cycle(row)
                                                          : path_cycle(row);
  if (r && k % keepalive_every_ == keepalive_every_ - 1) r = client_.keep_alive_no_reply();
  if (!r) {
    // Bring the link back in step before the next cycle: a reply still on its way would
    // otherwise answer the next cycle's request of the same opcode.
    client_.drain(std::min(client_.options().timeout, Milliseconds{100}));
  }
  row.replies = static_cast<std::uint32_t>(client_.replies_received() - before);
  return r;
}

Result<Experiment::CompassRead> Experiment::take_compass_reading(const Result<LsData>& reply) {
  // One LSREAD a cycle, never a second round trip: bytes ready give a new reading; a
  // transaction still pending (0x20) leaves its bytes for the next cycle; success with no
  // byte means no transaction is in flight (its LSWRITE came during the channel's DONE
  // tick or was lost, or a lost reply took the bytes), so a new one is started.
  CompassRead out;
  if (reply && reply->data.size > 0) {
    auto h = HiTechnicCompass::heading_of(*reply);
    if (!h) return h.error();
    compass_in_flight_ = false;
    // The brick took the reading about half-way through the transaction the LSWRITE began,
    // which reached it about half a round trip after it was sent.
    heading_deg_ = static_cast<double>(*h);
    heading_at_ = compass_requested_at_ + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(
                                              probe_.one_way_s + 0.5 * kCompassBusSeconds));
    out.fresh = true;
  } else if (reply) {
    compass_in_flight_ = false;
  } else if (reply.error().is_status(Status::BusError)) {
    // The transaction failed on the bus (a NACK retried three times, or no answer in
    // 100 ms): the channel's error is sticky until the next LSWRITE (c_lowspeed.c
    // cLowSpeedCtrl, LOWSPEED_ERROR; docs/firmware-audit.md row 61), so a new transaction
    // is started and this cycle goes on with the previous reading.
    compass_in_flight_ = false;
  } else if (!reply.error().is_status(Status::PendingCommunication)) {
    return reply.error();
  }
  if (!out.fresh) ++stale_samples_;
  return out;
}

Result<void> Experiment::orientation_cycle(TelemetryRow& row) {
  if (auto r = ensure_compass_request(); !r) return r.error();
  auto read = take_compass_reading(client_.call(LsRead{config_.compass_port}));
  row.t_s = seconds(clock_.now());
  if (!read) return read.error();
  row.fresh = read->fresh ? 1 : 0;
  const auto o = orientation_law(seconds(clock_.now()) + probe_.one_way_s, row);
  if (auto ok = check_powers(o.power_left, o.power_right); !ok) return ok.error();
  row.power_a = control::to_motor_power(o.power_left);
  row.power_b = control::to_motor_power(o.power_right);
  return send_held(client_, [&]() -> Result<void> {
    if (auto d = drive(o.power_left, o.power_right); !d) return d.error();
    return ensure_compass_request();
  });
}


Result<void> Experiment::path_cycle(TelemetryRow& row) {
  const bool compass = config_.uses_compass();
  // Both motors' counters in one reply: READ IO MAP of the output module's records
  // (c_comm.c, c_output.iom), then the compass's LSREAD pipelined behind it.
  const auto io = read_output_counters_request(std::min(config_.left_port, config_.right_port),
                                               std::max(config_.left_port, config_.right_port));
  if (!io) return io.error();
  if (auto r = client_.request(*io); !r) return r.error();
  if (compass) {
    if (auto r = ensure_compass_request(); !r) return r.error();
    if (auto r = client_.request(LsRead{config_.compass_port}); !r) return r.error();
  }
  auto map = client_.collect<ReadIoMap>();
  row.t_s = seconds(clock_.now());
  row.fresh = 1;
  if (!map) return map.error();
  if (map->module_id != io->module_id || map->data.size != io->count) {
    Error e = make_error(Errc::BadField, "the READ IO MAP reply is not the block asked for");
    e.opcode = static_cast<std::uint8_t>(Opcode::ReadIoMap);
    return e;
  }
  auto left = output_counters(*map, config_.left_port, io->offset);
  if (!left) return left.error();
  auto right = output_counters(*map, config_.right_port, io->offset);
  if (!right) return right.error();
  odometry_.update_from_counts(left->rotation_count, right->rotation_count);
  row.tacho_a = left->rotation_count;
  row.tacho_b = right->rotation_count;
  if (compass) {
    auto read = take_compass_reading(client_.collect<LsRead>());
    if (!read) return read.error();
    row.fresh = read->fresh ? 1 : 0;
    row.heading_deg = heading_deg_;
    if (read->fresh) fuse_compass();
  }
  const auto [left_power, right_power] = path_law(row);
  if (auto ok = check_powers(left_power, right_power); !ok) return ok.error();
  return send_held(client_, [&, left = left_power, right = right_power]() -> Result<void> {
    if (auto d = drive(left, right); !d) return d.error();
    if (compass) return ensure_compass_request();
    return {};
  });
}

void Experiment::fuse_compass() {
  // A stale reading is not fused again: the odometry carries the heading meanwhile.
  const double theta_compass = frame_.to_theta(heading_deg_);
  odometry_.set_theta(config_.heading_source == HeadingSource::Compass
                          ? theta_compass
                          : fusion_.update(odometry_.pose().theta_rad, theta_compass));
}

control::OrientationOutput Experiment::orientation_law(double effect_s, TelemetryRow& row) {
  control::OrientationOutput o;
  if (config_.law == ControlLaw::Paper) {
    o = orientation_.step(heading_deg_);
  } else {
    o = orientation_.step(control::HeadingSample{heading_deg_, seconds(heading_at_)}, effect_s);
  }
  row.heading_deg = heading_deg_;
  row.target_deg = orientation_.target();
  row.error_deg = o.error_deg;
  row.rate = o.rate;
  row.u = o.u;
  row.error_in_deg = o.predicted_error_deg;
  row.u_ctl = o.u_ctl;
  return o;
}

std::pair<double, double> Experiment::path_law(TelemetryRow& row) {
  const auto& pose = odometry_.pose();
  const auto o = tracker_.step(pose);
  row.x_m = pose.x_m;
  row.y_m = pose.y_m;
  row.theta_deg = control::rad_to_deg(pose.theta_rad);
  row.target_x_m = o.target.x();
  row.target_y_m = o.target.y();
  row.distance_m = o.finished ? 0.0 : o.distance_m;
  row.error_deg = o.finished ? 0.0 : o.error_deg;
  row.rate = o.rate;
  row.u = o.w_deg_s;
  row.error_in_deg = o.finished ? kNotMeasured : o.error_deg;
  row.u_ctl = o.finished ? kNotMeasured : o.u_ctl;
  row.power_a = control::to_motor_power(o.power_left);
  row.power_b = control::to_motor_power(o.power_right);
  if (o.finished) {
    finished_ = true;
    row.target_x_m = config_.waypoints.back().x();
    row.target_y_m = config_.waypoints.back().y();
    row.distance_m = (config_.waypoints.back() - Eigen::Vector2d{pose.x_m, pose.y_m}).norm();
  }
  return {o.power_left, o.power_right};
}

Result<void> Experiment::stop_motors(bool end_helper) {
  client_.abandon_pending();
  // Every motor braked at power 0, confirmed by its reply.
  const SetOutputState stop{kAllOutputPorts, 0, static_cast<std::uint8_t>(output_mode::kMotorOn | output_mode::kBrake),
                            RegulationMode::Idle, 0, RunState::Running, 0};
  if (helper_answered_) {
    // The helper's own stop (power 0, brake, then coast), then the direct stop, confirmed
    // by its reply, then the program's end. In that order: when a program that wrote to
    // Bluetooth ends, the firmware closes the stream (c_cmd.c cCmdCtrl, VM_RESET2), so
    // nothing can be confirmed after STOPPROGRAM on a Bluetooth link. Kept running (a
    // restart with new settings), the helper is reused at the next set-up.
    helper_active_ = helper_answered_ = false;
    if (auto s = helper_.stop(transport_); !s) client_.drain(Milliseconds{100});
    auto confirmed = client_.set_output_state(stop, ReplyRequest::Wanted);
    if (end_helper) (void)helper_.end();
    return confirmed;
  }
  return client_.set_output_state(stop, ReplyRequest::Wanted);
}

// ---- the brick helper ------------------------------------------------------------------

Result<void> Experiment::set_up_helper() {
  const bool stream = client_.link().carries_program_frames();
  transport_ = stream ? helper::Transport::Stream : helper::Transport::Mailbox;
  // The brick's period: over a stream it paces the loop, so it is the loop's rate; over
  // the mailbox the host reads the newest sample at its own rate, so the brick samples
  // faster (at most 10 ms old).
  double period_ms = 0;
  if (stream) {
    // Auto: 20 ms when the brick reads the compass each period (about 6 ms on the I2C bus
    // and 6 ms of the VM, CONTRACT.md section 5), 10 ms when it reads only the counters.
    const double auto_hz = config_.uses_compass() ? 1000.0 / helper::kDefaultPeriodMs : 100.0;
    const double asked = config_.rate_auto ? std::min(auto_hz, config_.rate_hz_cap) : config_.rate_hz;
    period_ms = std::clamp(std::round(1000.0 / asked), double{helper::kMinPeriodMs}, double{helper::kMaxPeriodMs});
    if (!config_.rate_auto && std::abs(1000.0 / period_ms - asked) > 0.01 * asked) {
      rate_warning_ = fmt::format("--rate {:g} Hz: the helper's period is {} to {} ms, so the loop runs at {:g} Hz",
                                  asked, helper::kMinPeriodMs, helper::kMaxPeriodMs, 1000.0 / period_ms);
    }
    config_.rate_hz = 1000.0 / period_ms;
  } else {
    period_ms = 10;
  }
  helper::HelloCommand hello;
  hello.nonce = static_cast<std::uint16_t>(
      std::chrono::duration_cast<std::chrono::microseconds>(clock_.now().time_since_epoch()).count() & 0xFFFF);
  hello.period_ms = static_cast<std::uint16_t>(period_ms);
  // The watchdog outlasts a few host cycles, so a late cycle does not trip it.
  const double host_period_ms = 1000.0 / std::max(1.0, config_.rate_hz);
  hello.watchdog_ms = static_cast<std::uint16_t>(
      std::clamp(std::max(config_.helper_watchdog_ms, 3 * host_period_ms), double{helper::kMinWatchdogMs},
                 double{helper::kMaxWatchdogMs}));
  hello.compass_port = config_.uses_compass() ? config_.compass_port : helper::kNoPort;
  hello.left_port = config_.left_port;
  hello.right_port = config_.right_port;
  hello.transport = transport_;

  // Install (unless the brick has a file of this size), start (unless it runs), shake
  // hands. A file that runs but does not answer is foreign or stale: replaced, once.
  protocol::HelperInstall installed;
  bool reused = false;
  Result<helper::Hello> answer = make_error(Errc::Timeout);
  for (int attempt = 0; attempt < 2; ++attempt) {
    const bool force = attempt > 0;
    if (force) {
      if (auto s = client_.stop_program(); !s && !s.error().is_status(Status::NoActiveProgram)) return s.error();
    }
    auto inst = helper_.install(config_.helper_rxe, {}, force);
    if (!inst) return inst.error();
    installed.uploaded = installed.uploaded || inst->uploaded;
    installed.bytes = inst->bytes;
    installed.telegrams += inst->telegrams;
    // A file the firmware does not run (start times out), or that does not answer, or
    // answers another version or period: not our helper, replaced once.
    if (auto s = helper_.start(Milliseconds{4000}, &reused); !s) {
      if (s.error().code != Errc::Timeout || attempt > 0) return s.error();
      answer = s.error();
      continue;
    }
    hello.nonce = static_cast<std::uint16_t>(hello.nonce + attempt);
    answer = helper_.handshake(hello);
    if (answer && (answer->version != helper::kVersion || answer->period_ms != hello.period_ms)) {
      answer = make_error(Errc::BadField, "the helper answered with another version or period");
      continue;
    }
    if (answer || answer.error().code != Errc::Timeout) break;
  }
  if (!answer) return answer.error();
  // From here the helper runs, configured and sampling: a failure is a failed set-up, not a
  // fall-back (stop_motors ends the helper either way).
  helper_answered_ = true;
  have_sample_ = false;
  offset_known_ = false;
  // The first sample ties the compass frame to the odometry frame.
  for (int tries = 0; tries < 50; ++tries) {
    std::optional<helper::Sample> first;
    if (stream) {
      auto s = helper_.next_sample(Milliseconds{std::max(250, 3 * hello.period_ms)});
      if (!s) return s.error();
      first = *s;
    } else {
      auto s = helper_.poll_sample();
      if (!s) return s.error();
      first = *s;
      if (!first) {
        clock_.sleep_for(std::chrono::milliseconds{hello.period_ms});
        continue;
      }
    }
    if (config_.uses_compass() && first->heading_deg < 0) continue;
    if (config_.uses_compass()) {
      frame_ = control::CompassFrame{static_cast<double>(first->heading_deg), 0.0};
      heading_deg_ = first->heading_deg;
      heading_at_ = clock_.now();
    }
    last_sample_ = *first;
    have_sample_ = true;
    odometry_.update_from_counts(first->left_count, first->right_count);
    break;
  }
  if (!have_sample_) {
    return make_error(Errc::BadField, config_.uses_compass()
                                          ? "the helper's samples have no compass heading (flag 2): is the "
                                            "HiTechnic compass on the compass port?"
                                          : "the helper sent no usable first sample");
  }
  helper_active_ = true;
  mode_note_ = fmt::format("helper {} ({}): {} every {} ms, watchdog {} ms{}", helper::kFileName,
                           stream ? "frames pushed on the Bluetooth stream, 0 replies a cycle"
                                  : "newest sample by MESSAGEREAD, 1 reply a cycle",
                           stream ? "a sample frame" : "a brick sample", hello.period_ms, answer->watchdog_ms,
                           reused ? "; it was running already (reused)"
                           : installed.uploaded ? fmt::format("; uploaded {} bytes in {} WRITEs",
                                                                   installed.bytes, installed.telegrams)
                                                 : std::string{"; found on the brick"});
  return {};
}

void Experiment::take_sample(const helper::Sample& s, Clock::time_point arrived, TelemetryRow& row,
                             std::uint32_t skipped) {
  // The brick's clock against the host's: the fastest sample seen bounds the offset (a
  // minimum filter, as NTP and PTP take the least-delayed exchange), less the shortest
  // one-way delay the probe saw.
  const double arrived_ms = std::chrono::duration<double, std::milli>(arrived - origin_).count();
  const double seen = arrived_ms - static_cast<double>(s.brick_ms);
  if (!offset_known_ || seen - min_one_way_ms_ < clock_offset_ms_) {
    clock_offset_ms_ = seen - min_one_way_ms_;
    offset_known_ = true;
  }
  row.brick_ms = s.brick_ms;
  row.link_ms = seen - clock_offset_ms_;
  row.helper_flags = s.flags;
  if (have_sample_) {
    row.sample_dt_ms = static_cast<double>(static_cast<std::uint32_t>(s.brick_ms - last_sample_.brick_ms));
    // Samples between this one and the last: over a stream lost on the way (or not sent,
    // flag 4); in the mailbox replaced by newer ones before the host read them.
    const auto gap = static_cast<std::uint16_t>(s.seq - last_sample_.seq);
    if (gap > skipped + 1u) {
      (transport_ == helper::Transport::Stream ? samples_lost_ : samples_skipped_) += gap - 1u - skipped;
    }
  }
  if (s.flags & helper::flag::kWatchdog) ++watchdog_samples_;
  last_sample_ = s;
  have_sample_ = true;
}

Result<void> Experiment::helper_cycle(TelemetryRow& row) {
  bool fresh = false;
  const double period_ms = 1000.0 / config_.rate_hz;
  if (transport_ == helper::Transport::Stream) {
    auto s = helper_.next_sample(Milliseconds{static_cast<std::int64_t>(std::max(250.0, 4 * period_ms))});
    if (!s) return s.error();
    // Behind: several samples waited; the newest one counts, the others are skipped.
    std::uint32_t skipped = 0;
    while (client_.frames_waiting() > 0) {
      auto newer = helper_.next_sample(Milliseconds{0});
      if (!newer) break;
      ++skipped;
      s = newer;
    }
    samples_skipped_ += skipped;
    take_sample(*s, clock_.now(), row, skipped);
    fresh = true;
  } else {
    auto s = helper_.poll_sample();
    if (!s) return s.error();
    if (*s) {
      take_sample(**s, clock_.now(), row);
      fresh = true;
    }
  }
  row.t_s = seconds(clock_.now());
  const auto& sample = last_sample_;
  // When the brick took the sample, on the host's clock.
  const double sample_s =
      offset_known_ ? (static_cast<double>(sample.brick_ms) + clock_offset_ms_) / 1000.0 : row.t_s;
  const bool compass_ok = sample.heading_deg >= 0;
  if (config_.uses_compass() && compass_ok && fresh) {
    heading_deg_ = sample.heading_deg;
    heading_at_ = origin_ + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(sample_s));
  }
  const bool heading_fresh = fresh && (!config_.uses_compass() || compass_ok);
  if (!heading_fresh) ++stale_samples_;
  row.fresh = heading_fresh ? 1 : 0;
  // A command takes effect once it has crossed the link (no reply, so no turnaround) and
  // the helper's next cycle takes it: the one-way delay and half a brick period on average.
  const double effect_s = seconds(clock_.now()) + (min_one_way_ms_ + 0.5 * period_ms) / 1000.0;
  double left = 0, right = 0;
  if (config_.kind == ExperimentKind::Orientation) {
    const auto o = orientation_law(effect_s, row);
    row.tacho_a = sample.left_count;
    row.tacho_b = sample.right_count;
    left = o.power_left, right = o.power_right;
  } else {
    if (fresh) odometry_.update_from_counts(sample.left_count, sample.right_count);
    row.tacho_a = sample.left_count;
    row.tacho_b = sample.right_count;
    if (config_.uses_compass()) {
      row.heading_deg = heading_deg_;
      if (heading_fresh) fuse_compass();
    }
    std::tie(left, right) = path_law(row);
  }
  if (auto ok = check_powers(left, right); !ok) return ok.error();
  row.power_a = control::to_motor_power(left);
  row.power_b = control::to_motor_power(right);
  return helper_.drive(control::to_motor_power(left), control::to_motor_power(right));
}

std::optional<ExperimentKind> parse_experiment(std::string_view s) {
  if (s == "orientation") return ExperimentKind::Orientation;
  if (s == "path") return ExperimentKind::Path;
  return std::nullopt;
}

std::optional<ControlLaw> parse_control_law(std::string_view s) {
  if (s == "paper") return ControlLaw::Paper;
  if (s == "compensated") return ControlLaw::Compensated;
  return std::nullopt;
}

std::optional<LinkMode> parse_link_mode(std::string_view s) {
  if (s == "auto") return LinkMode::Auto;
  if (s == "direct") return LinkMode::Direct;
  if (s == "helper") return LinkMode::Helper;
  return std::nullopt;
}

const char* link_mode_name(LinkMode m) {
  switch (m) {
    case LinkMode::Auto: return "auto";
    case LinkMode::Direct: return "direct";
    case LinkMode::Helper: return "helper";
  }
  return "?";
}

std::optional<HeadingSource> parse_heading_source(std::string_view s) {
  if (s == "odometry") return HeadingSource::Odometry;
  if (s == "compass") return HeadingSource::Compass;
  if (s == "fused") return HeadingSource::Fused;
  return std::nullopt;
}

Result<std::vector<Eigen::Vector2d>, std::string> parse_waypoints(std::string_view s) {
  std::vector<Eigen::Vector2d> out;
  auto number = [](std::string_view t, double& v) {
    while (!t.empty() && t.front() == ' ') t.remove_prefix(1);
    while (!t.empty() && t.back() == ' ') t.remove_suffix(1);
    const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
    return !t.empty() && ec == std::errc{} && end == t.data() + t.size() && std::isfinite(v) && std::abs(v) < 1000;
  };
  std::size_t start = 0;
  while (start <= s.size()) {
    const auto semi = s.find(';', start);
    const auto item = s.substr(start, semi == std::string_view::npos ? std::string_view::npos : semi - start);
    const auto comma = item.find(',');
    double x = 0, y = 0;
    if (comma == std::string_view::npos || !number(item.substr(0, comma), x) || !number(item.substr(comma + 1), y)) {
      return fmt::format("bad waypoint '{}': waypoints are \"X,Y;X,Y;...\" in metres, e.g. \"1,0;1,1\"", item);
    }
    out.emplace_back(x, y);
    if (semi == std::string_view::npos) break;
    start = semi + 1;
  }
  return out;
}

}  // namespace nxtloop::daemon
