// SPDX-License-Identifier: GPL-3.0-or-later
// A classroom service in the test's process: robots r1 (orientation, running) and r2 (idle)
// on emulated bricks, and any more a test gives, behind an HttpApi on a free loopback port,
// with a client (and the token, if given).
#pragma once

// Eigen (through the daemon's headers) before httplib.h: <resolv.h>, which httplib pulls in,
// defines a macro `_res` that Eigen uses as a parameter name.
#include "daemon/service/classroom_config.hpp"
#include "daemon/service/classroom_robot.hpp"
#include "daemon/service/http_api.hpp"

#include <gtest/gtest.h>
#include <httplib.h>
#include <unistd.h>

#include <chrono>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

namespace nxtloop::daemon {

struct Classroom {
  using json = nlohmann::json;
  // fibers: the service's default (robot_loop = "fibers"): the robots' loops on one shared
  // fiber loop; false: a thread each.
  explicit Classroom(const std::string& extra_robot = "", const std::string& token = "", bool fibers = true) {
    if (fibers) runtime = std::make_unique<RobotRuntime>();
    std::string text = "[server]\nlisten = \"127.0.0.1:0\"\nlog_dir = \"/tmp/nxtloop-classroom-" +
                       std::to_string(::getpid()) + "\"\n";
    if (!token.empty()) text += "token = \"" + token + "\"\n";
    text += "[[robot]]\nname = \"r1\"\nexperiment = \"orientation\"\ntarget_deg = 90\n";
    text += "[[robot]]\nname = \"r2\"\nexperiment = \"idle\"\n";
    text += extra_robot;
    auto cfg = parse_classroom_config(text, "test.toml");
    EXPECT_TRUE(cfg.ok()) << cfg.error();
    config = *cfg;
    for (const auto& r : config.robots) {
      robots.push_back(std::make_unique<ClassroomRobot>(r, config.server.log_dir, runtime.get()));
    }
    api = std::make_unique<HttpApi>(config.server, robots);
    api->set_runtime(runtime.get());
    const auto bound = api->bind("127.0.0.1", 0);
    port = bound ? *bound : -1;
    for (auto& r : robots) r->start_thread();
    server = std::thread{[this] { api->serve(); }};
    client = std::make_unique<httplib::Client>("127.0.0.1", port);
    client->set_read_timeout(5, 0);
    if (!token.empty()) client->set_bearer_token_auth(token);
  }
  ~Classroom() {
    api->stop();
    server.join();
    for (auto& r : robots) r->shut_down();
  }
  json get(const std::string& path, int expect = 200) {
    auto res = client->Get(path);
    EXPECT_TRUE(res) << path;
    if (!res) return {};
    EXPECT_EQ(res->status, expect) << path << ": " << res->body;
    return json::parse(res->body, nullptr, false);
  }
  int post(const std::string& path, const std::string& body, std::string* out = nullptr) {
    auto res = client->Post(path, body, "application/json");
    if (!res) return -1;
    if (out) *out = res->body;
    return res->status;
  }
  template <class Pred>
  bool eventually(Pred p, std::chrono::milliseconds limit = std::chrono::seconds{10}) {
    const auto end = std::chrono::steady_clock::now() + limit;
    while (std::chrono::steady_clock::now() < end) {
      if (p()) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds{20});
    }
    return false;
  }
  ClassroomConfig config;
  std::unique_ptr<RobotRuntime> runtime;  // before the robots: outlives them
  std::vector<std::unique_ptr<ClassroomRobot>> robots;
  std::unique_ptr<HttpApi> api;
  int port = -1;
  std::thread server;
  std::unique_ptr<httplib::Client> client;
};

}  // namespace nxtloop::daemon
