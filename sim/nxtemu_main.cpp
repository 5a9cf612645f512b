// SPDX-License-Identifier: GPL-3.0-or-later
// nxtemu: an emulated NXT brick for any NXT client, on a pseudo-terminal (as /dev/rfcommN)
// or over TCP, in real time.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <atomic>
#include <csignal>
#include <cstdio>

#include "protocol/brick_spec.hpp"
#include "protocol/clock.hpp"
#include "protocol/logging.hpp"
#include "sim/brick_server.hpp"
#include "sim/stream_server.hpp"

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }
}  // namespace

int main(int argc, char** argv) {
  using namespace nxtloop;
  CLI::App app{"nxtemu: an emulated LEGO NXT brick (motors, wheels, HiTechnic compass) that "
               "answers the direct-command protocol byte for byte"};
  app.set_version_flag("--version", std::string{NXTLOOP_VERSION});
  std::string pty_path, tcp_address, latency_text = "usb", robot_file, name, log_level = "info";
  double heading = -1, battery_mv = 0;
  std::uint64_t seed = 1;
  sim::FaultPlan faults;
  std::string delay_spike;
  auto* pty = app.add_option("--pty", pty_path, "Create a pseudo-terminal and a symlink PATH to it");
  auto* tcp = app.add_option("--tcp", tcp_address,
                             "Listen on [HOST:]PORT (HOST defaults to 127.0.0.1; PORT 0 picks a free one)");
  pty->excludes(tcp);
  app.add_option("--latency", latency_text, "none, usb, bt, or REPLY_MS[:GAP_MS]")->capture_default_str();
  app.add_option("--robot", robot_file, "A robot file (TOML) with the robot's parameters");
  app.add_option("--heading", heading, "Initial compass heading in degrees")->check(CLI::Range(0.0, 360.0));
  app.add_option("--name", name, "The brick's name (at most 15 characters)");
  app.add_option("--seed", seed, "Seed of the noise and latency generators")->capture_default_str();
  app.add_option("--battery-mv", battery_mv, "Battery level in millivolts")->check(CLI::Range(4000.0, 10000.0));
  app.add_option("--drop-after-telegrams", faults.drop_after_telegrams, "Fault: drop the link after N telegrams");
  app.add_option("--drop-after-seconds", faults.drop_after_s, "Fault: drop the link after S seconds");
  app.add_option("--delay-spike", delay_spike, "Fault: RATE:MS, delay that share of replies by MS more");
  app.add_option("--corrupt-rate", faults.corrupt_rate, "Fault: share of replies with a flipped bit")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--i2c-error-rate", faults.i2c_error_rate, "Fault: share of I2C transactions failing")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--battery-sag", faults.battery_sag_mv_per_s, "Fault: battery loses MV_PER_S");
  app.add_option("--sleep-after", faults.sleep_after_s, "Fault: the brick falls asleep after S seconds");
  app.add_option("--log-level", log_level, "trace, debug (every telegram in hex), info, warn, error, off")
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  auto fail = [](const std::string& why) {
    std::fprintf(stderr, "nxtemu: %s\n", why.c_str());
    return 2;
  };
  if (pty_path.empty() && tcp_address.empty()) return fail("say where to serve: --pty PATH or --tcp [HOST:]PORT");
  const auto level = logging::parse_level(log_level);
  if (!level) return fail("--log-level: expected trace, debug, info, warn, error or off");
  logging::set_level(*level);
  auto latency = sim::parse_link_latency(latency_text);
  if (!latency) return fail(latency.error());
  if (!delay_spike.empty()) {
    if (std::sscanf(delay_spike.c_str(), "%lf:%lf", &faults.delay_spike_rate, &faults.delay_spike_ms) != 2 ||
        faults.delay_spike_rate < 0 || faults.delay_spike_rate > 1 || faults.delay_spike_ms < 0) {
      return fail("--delay-spike: expected RATE:MS, e.g. 0.05:200");
    }
  }
  sim::RobotConfig robot;
  if (!robot_file.empty()) {
    auto loaded = sim::load_robot_config(robot_file);
    if (!loaded) return fail(loaded.error());
    robot = std::move(*loaded);
  }
  if (!name.empty()) {
    if (name.size() > 15) return fail("--name: at most 15 characters");
    robot.name = name;
  }
  if (heading >= 0) robot.compass.initial_heading_deg = heading;
  if (battery_mv > 0) robot.battery_mv = battery_mv;

  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  ::sigaction(SIGTERM, &sa, nullptr);
  ::sigaction(SIGINT, &sa, nullptr);
  ::signal(SIGPIPE, SIG_IGN);

  protocol::SteadyClock clock;
  sim::EmulatedBrick brick{robot, seed};
  std::string reason;
  if (!pty_path.empty()) {
    auto endpoint = sim::PtyEndpoint::create(pty_path);
    if (!endpoint) return fail(endpoint.error());
    sim::BrickServer server{brick, *latency, faults, seed, "pty:" + pty_path};
    std::printf("ready pty %s -> %s\n", pty_path.c_str(), endpoint->slave_path().c_str());
    std::fflush(stdout);
    reason = sim::serve_pty(server, *endpoint, clock, g_stop);
  } else {
    std::string host = "127.0.0.1", port_text = tcp_address;
    if (const auto colon = tcp_address.rfind(':'); colon != std::string::npos) {
      host = tcp_address.substr(0, colon);
      port_text = tcp_address.substr(colon + 1);
      if (host.size() > 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
    }
    int port = -1;
    if (std::sscanf(port_text.c_str(), "%d", &port) != 1 || port < 0 || port > 65535) {
      return fail("--tcp: expected [HOST:]PORT, e.g. 9000 or 127.0.0.1:9000 or [::1]:9000");
    }
    auto endpoint = sim::TcpEndpoint::listen(host, static_cast<std::uint16_t>(port));
    if (!endpoint) return fail(endpoint.error());
    sim::BrickServer server{brick, *latency, faults, seed, "tcp:" + endpoint->address()};
    std::printf("ready tcp %s\n", endpoint->address().c_str());
    std::fflush(stdout);
    reason = sim::serve_tcp(server, *endpoint, clock, g_stop);
  }
  std::fprintf(stderr, "nxtemu: %s\n", reason.c_str());
  return 0;
}
