// SPDX-License-Identifier: GPL-3.0-or-later
// nxtloopd: the classroom service: many robots, each its own loop, a local HTTP API.
#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <pthread.h>

#include <csignal>
#include <thread>

#include "daemon/service/classroom_config.hpp"
#include "daemon/service/classroom_robot.hpp"
#include "daemon/service/http_api.hpp"
#include "daemon/service/mqtt_bridge.hpp"
#include "daemon/loop/telemetry.hpp"
#include "protocol/logging.hpp"

int main(int argc, char** argv) {
  using namespace nxtloop;
  CLI::App app{"nxtloopd: runs a classroom of NXT robots, each with its own brick, experiment, target and gains, "
               "behind a local HTTP API"};
  app.set_version_flag("--version", std::string{NXTLOOP_VERSION});
  std::string config_path, log_level = "info";
  app.add_option(
         "--config", config_path,
         "The configuration file (TOML; daemon/examples/classroom.toml documents every key)")
      ->required();
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error or off")
      ->check(CLI::Validator{
          [](std::string& s) {
            return logging::parse_level(s)
                       ? std::string{}
                       : "expected trace, debug, info, warn, error or off, not '" + s + "'";
          },
          ""})
      ->capture_default_str();
  // A bad option: status 2 and one line, as a bad configuration file.
  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {  // --help, --version
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::string message = e.what();
    for (auto& ch : message) {
      if (ch == '\n' || ch == '\r') ch = ' ';
    }
    const bool names_the_value = dynamic_cast<const CLI::ValidationError*>(&e) != nullptr;
    fmt::print(stderr, "nxtloopd: {}{}\n", message,
               names_the_value ? "" : " (--help lists the options)");
    return 2;
  }
  logging::set_level(*logging::parse_level(log_level));
  auto config = daemon::load_classroom_config(config_path);
  if (!config) {
    fmt::print(stderr, "{}\n", config.error());
    return 2;
  }
  // Signals go to one thread, which stops the server; every other thread blocks them.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  ::signal(SIGPIPE, SIG_IGN);

  // Files a killed daemon left with a torn last row are mended before any new run.
  for (const auto& line : daemon::repair_torn_files(config->server.log_dir)) fmt::print(stderr, "nxtloopd: {}\n", line);
  // Made after the signals are blocked (its threads inherit the mask), before the robots.
  std::unique_ptr<daemon::RobotRuntime> runtime;
  if (config->server.robot_loop != "fibers" && config->server.phase_budget_us != 0) {
    fmt::print(stderr, "nxtloopd: phase_budget_us has no effect with robot_loop = \"{}\" (it sizes the fiber loop's phases)\n",
               config->server.robot_loop);
  }
  if (config->server.robot_loop == "fibers") runtime = std::make_unique<daemon::RobotRuntime>(
      config->server.robot_loop_threads, std::chrono::microseconds{config->server.phase_budget_us});
  std::vector<std::unique_ptr<daemon::ClassroomRobot>> robots;
  for (const auto& r : config->robots) {
    robots.push_back(std::make_unique<daemon::ClassroomRobot>(r, config->server.log_dir, runtime.get()));
  }
  daemon::HttpApi api{config->server, robots};
  api.set_runtime(runtime.get());
  const auto bound = api.bind(config->server.host, config->server.port);
  if (!bound) {
    fmt::print(stderr, "nxtloopd: {}\n", bound.error());
    return 1;
  }
  const int port = *bound;
  if (const auto warning = daemon::plain_http_warning(config->server); !warning.empty()) {
    fmt::print(stderr, "nxtloopd: warning: {}\n", warning);
  }
  for (auto& r : robots) r->start_thread();
  // The broker, if any: joined in the background (control never waits on it).
  std::unique_ptr<daemon::MqttBridge> bridge;
  if (config->mqtt.enabled()) {
    bridge = std::make_unique<daemon::MqttBridge>(config->mqtt, robots);
    api.set_broker(config->mqtt.site, config->mqtt.websocket_url, bridge->client_id());
    if (auto started = bridge->start(); !started) {
      fmt::print(stderr, "nxtloopd: {}\n", started.error());
      for (auto& r : robots) r->shut_down();
      return 2;
    }
  }
  std::thread waiter{[&] {
    int sig = 0;
    sigwait(&signals, &sig);
    fmt::print(stderr, "nxtloopd: {}: stopping every robot\n", sig == SIGINT ? "SIGINT" : "SIGTERM");
    api.stop();
  }};
  const bool v6 = config->server.host.find(':') != std::string::npos;
  fmt::print("ready {}://{}{}{}:{}/ ({} robots)\n", config->server.tls_cert_file.empty() ? "http" : "https",
             v6 ? "[" : "", config->server.host, v6 ? "]" : "", port, robots.size());
  std::fflush(stdout);
  api.serve();
  for (auto& r : robots) r->begin_shut_down();
  for (auto& r : robots) r->shut_down();  // motors stopped, CSVs flushed
  if (bridge) {
    std::this_thread::sleep_for(std::chrono::milliseconds{150});  // the robots' last states published
    bridge->stop();                                                // then "offline"
  }
  if (waiter.joinable()) {
    pthread_kill(waiter.native_handle(), SIGTERM);  // if the server stopped for another reason
    waiter.join();
  }
  return 0;
}
