// SPDX-License-Identifier: GPL-3.0-or-later
// The classroom service's configuration file (TOML): the server, and one [[robot]] table
// per robot. Every error stops the daemon before it starts, as "FILE:LINE: message".
#pragma once

#include <string>
#include <vector>

#include "daemon/loop/experiment.hpp"
#include "protocol/result.hpp"

namespace nxtloop::daemon {

enum class RobotExperiment { Idle, Orientation, Path };

struct ServerSettings {
  std::string listen = "127.0.0.1:8080";
  std::string host = "127.0.0.1";
  int port = 8080;
  std::string token;  // required for a non-loopback address
  std::string log_dir = "runs";
  std::string helper_file;  // the brick helper's .rxe; empty: the one built with nxtloop
  std::size_t max_streams = 256;  // open telemetry streams; the next gets 503
  // Connections from one address that have not shown the token (those that have are not
  // counted); past it the address's oldest such connection is closed for the new one.
  std::size_t max_connections_per_client = 32;
  std::string tls_cert_file, tls_key_file;  // HTTPS when both are given (PEM)
  // How the robots' loops run: "fibers" (default: every robot whose link allows it on one
  // fiber loop, its deadlines on a shared grid, one telemetry drain; classroom_robot.hpp) or
  // "threads" (a thread and a telemetry writer thread per robot, as before issue 13).
  std::string robot_loop = "fibers";
  unsigned robot_loop_threads = 1;  // with "fibers": how many fiber loops (1 to 4), robots dealt in turn
  // With "fibers": how long the robots that share a deadline take to start, one after
  // another, at most (daemon/loop/deadline_grid.hpp): larger, fewer wake-ups and later
  // starts; 0: a thirtieth of the period.
  unsigned phase_budget_us = 0;
};

// The warning a daemon prints at start when its token would cross the network in clear (a
// non-loopback address without TLS); empty when there is none.
std::string plain_http_warning(const ServerSettings& s);

struct RobotSettings {
  std::string name;
  std::string brick = "emu";
  RobotExperiment experiment = RobotExperiment::Idle;
  ExperimentConfig config;  // target, waypoints, gains, rate, heading source, ...
  std::string emu_latency = "usb";
  double emu_heading_deg = 0.0;
  std::uint64_t seed = 1;
  std::uint64_t emu_drop_after_telegrams = 0;  // fault injection, for tests and drills
  // A fault campaign on the emulated brick (sim/fault_plan.hpp): episodes of every class,
  // this many seconds apart on average, drawn from `seed`; 0: none.
  double emu_fault_gap_s = 0.0;
  int line = 0;  // where the [[robot]] table starts, for messages
};

// [mqtt]: the daemon joins a broker (daemon/service/mqtt_bridge.hpp); no url, no broker.
struct MqttSettings {
  std::string url;  // mqtt://HOST:PORT or mqtts://HOST:PORT (TLS)
  std::string host;
  int port = 1883;
  bool tls = false;
  std::string site = "classroom";  // the topic tree's second level: nxtloop/<site>/...
  std::string client_id;           // default nxtloopd-<host name>
  std::string username, password;
  std::string ca_file, cert_file, key_file;  // TLS: the broker's CA; a client certificate
  std::string websocket_url;                 // for the dashboard: ws://HOST:PORT of the broker
  bool enabled() const { return !url.empty(); }
};

struct ClassroomConfig {
  ServerSettings server;
  MqttSettings mqtt;
  std::vector<RobotSettings> robots;
};

Result<ClassroomConfig, std::string> load_classroom_config(const std::string& path);
Result<ClassroomConfig, std::string> parse_classroom_config(const std::string& text, const std::string& path);

// True for 127.0.0.0/8, ::1 and localhost.
bool is_loopback(const std::string& host);

}  // namespace nxtloop::daemon
