// SPDX-License-Identifier: GPL-3.0-or-later
// nxtloopd: the classroom service: many robots, each its own loop, a local HTTP API.
#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <pthread.h>

#include <sys/resource.h>

#include <algorithm>
#include <condition_variable>
#include <csignal>
#include <mutex>
#include <thread>

#include "daemon/service/classroom_config.hpp"
#include "daemon/service/classroom_robot.hpp"
#include "daemon/service/http_api.hpp"
#include "daemon/service/mqtt_bridge.hpp"
#include "daemon/loop/telemetry.hpp"
#include "protocol/logging.hpp"

namespace {

// How long a signal's stop may take, from the signal to the exit.
constexpr std::chrono::milliseconds kExitBound{4500};

// Every connection is a descriptor: 1 024 of them, the robots' links and the log files need
// more than the usual soft limit of 1 024.
void raise_descriptor_limit() {
  rlimit l{};
  if (::getrlimit(RLIMIT_NOFILE, &l) != 0 || l.rlim_cur >= 8192) return;
  l.rlim_cur = std::min<rlim_t>(l.rlim_max, 8192);
  ::setrlimit(RLIMIT_NOFILE, &l);
}

}  // namespace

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
  sigaddset(&signals, SIGUSR2);  // main's word to the signal thread that it is done
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  raise_descriptor_limit();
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
  // A signal stops the server; then every robot's motors are stopped, and the process exits
  // within kExitBound whatever its request workers or its broker do (a worker's request is
  // not waited for: its answer would go nowhere).
  std::mutex exit_mutex;
  std::condition_variable exited;
  bool done = false;
  std::thread waiter{[&] {
    int sig = 0;
    for (;;) {
      sigwait(&signals, &sig);
      if (sig != SIGUSR2) break;
      std::lock_guard lock{exit_mutex};
      if (done) return;  // main's own: it stopped for another reason (another's SIGUSR2 is ignored)
    }
    fmt::print(stderr, "nxtloopd: {}: stopping every robot\n", sig == SIGINT ? "SIGINT" : "SIGTERM");
    api.stop();
    std::unique_lock lock{exit_mutex};
    if (!exited.wait_for(lock, kExitBound, [&] { return done; })) {
      fmt::print(stderr, "nxtloopd: still stopping after {} s: exiting now\n",
                 std::chrono::duration<double>(kExitBound).count());
      std::fflush(stderr);
      std::_Exit(1);
    }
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
  const bool idle = api.quiesce(std::chrono::milliseconds{500});
  {
    std::lock_guard lock{exit_mutex};
    done = true;
  }
  exited.notify_all();
  if (waiter.joinable()) {
    pthread_kill(waiter.native_handle(), SIGUSR2);  // if the server stopped for another reason
    waiter.join();
  }
  if (!idle) {
    // A worker still runs a request (a surface's drawing, a check to its budget): its answer
    // would go nowhere, and the robots are stopped and their CSVs flushed.
    fmt::print(stderr, "nxtloopd: a request was still being served: not waited for\n");
    std::fflush(nullptr);
    std::_Exit(0);
  }
  return 0;
}
