// SPDX-License-Identifier: GPL-3.0-or-later
// Issue 24: what a curious student or a stranger on the school network tried against
// nxtloopd, each attack kept as a test. The promises: nothing crashes, a stop always gets
// through, nothing that is not a motor power reaches a motor. (bench/hostile_campaign.py runs
// them all together against the daemon's process, with the emulators' own logs.)
#include "tests/support/classroom_fixture.hpp"

#include <gtest/gtest.h>
#include <sys/resource.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "daemon/loop/controller_choice.hpp"
#include "daemon/service/bounded_json.hpp"
#include "daemon/service/classroom_config.hpp"
#include "daemon/service/http_api.hpp"
#include "daemon/service/http_server.hpp"
#include "tests/support/raw_http_client.hpp"

namespace nxtloop::daemon {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;

const std::string kToken = "s3cret";

std::string read_text(const std::string& path) {
  std::ifstream in{path};
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The example fuzzy PD with a term and a rule added to it.
std::string example_with(const std::string& error_term, const std::string& rule) {
  std::string text = read_text(NXTLOOP_EXAMPLES_DIR "/controllers/fuzzy-pd-orientation.fll");
  const auto input = text.find("  term: positive Ramp -18 18\n");
  text.insert(input, error_term + "\n");
  text += rule + "\n";
  return text;
}

std::string controller_body(const std::string& text, const std::string& name = "mine.fll") {
  return json{{"kind", "fll"}, {"name", name}, {"text", text}}.dump();
}

// A stop sent as a teacher would (a new connection from its own address), and its status.
int teachers_stop(int port, const std::string& robot, const char* from = "127.0.0.2") {
  testing::RawClient c{port, from};
  if (!c.connected) return -1;
  c.send("POST /api/robots/" + robot + "/stop HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " + kToken +
         "\r\nContent-Length: 0\r\nConnection: close\r\n\r\n");
  c.wait_closed(10s);
  if (c.got.rfind("HTTP/1.1 ", 0) != 0) return -1;
  return std::stoi(c.got.substr(9, 3));
}

// Item 1: an FLL whose error input had a Function of 1 500 terms passed the check on an
// 8 MiB worker stack and overflowed the robot fiber's 256 KiB one at start (SIGSEGV, the
// whole class down). The file's limits refuse it, naming the line.
TEST(HostileClient, AControllerPastTheFilesLimitsIsRefusedAndTheRobotRunsOn) {
  Classroom c{"", kToken};
  std::string deep = "x";
  for (int i = 0; i < 1499; ++i) deep += "+x";
  const auto text = example_with("  term: deep Function " + deep, "  rule: if error is deep then u is positive");
  std::string answer;
  EXPECT_EQ(c.post("/api/robots/r2/controller", controller_body(text), &answer), 400) << answer;
  EXPECT_NE(answer.find("mine.fll:"), std::string::npos) << answer;
  // Within the limits, a Function term loads (and its robot runs with it).
  const auto fine = example_with("  term: bump Function 1/(1+x*x)", "  rule: if error is bump then u is zero");
  EXPECT_EQ(c.post("/api/robots/r2/controller", controller_body(fine), &answer), 200) << answer;
  EXPECT_EQ(c.post("/api/robots/r2/start", ""), 200);
  ASSERT_TRUE(c.eventually([&] { return c.get("/api/robots/r2")["counters"]["cycles"].get<int>() > 10; }));
  EXPECT_EQ(teachers_stop(c.port, "r2"), 200);
}

// Item 5: four uploads of an 805-byte Mamdani FLL with `defuzzifier: Centroid 100000000`
// held every request worker for 35 minutes (every stop timed out). The resolution's limit
// refuses it before any evaluation. (That a stop never waits for a busy worker is
// HttpServer.ControlRequestsAreAnsweredWithNoWorker's, with a worker held for good.)
TEST(HostileClient, AHugeDefuzzifierResolutionIsRefusedBeforeAnyEvaluation) {
  Classroom c{"", kToken};
  ASSERT_TRUE(c.eventually([&] { return c.get("/api/robots/r1")["state"] == "running"; }));
  const std::string mamdani =
      "Engine: slow\nInputVariable: error\n  range: -180 180\n  term: n Triangle -360 -180 0\n"
      "  term: p Triangle 0 180 360\nInputVariable: rate\n  range: -1000 1000\n  term: any Rectangle -1000 1000\n"
      "OutputVariable: u\n  range: -100 100\n  aggregation: Maximum\n  defuzzifier: Centroid 100000000\n"
      "  default: 0\n  term: n Triangle -100 -50 0\n  term: p Triangle 0 50 100\nRuleBlock: r\n"
      "  conjunction: Minimum\n  implication: Minimum\n  activation: General\n"
      "  rule: if error is n then u is n\n  rule: if error is p then u is p\n";
  std::vector<std::thread> uploads;
  std::atomic<int> refused{0};
  for (int i = 0; i < 4; ++i) {
    uploads.emplace_back([&] {
      httplib::Client client{"127.0.0.1", c.port};
      client.set_bearer_token_auth(kToken);
      client.set_read_timeout(30, 0);
      auto res = client.Post("/api/robots/r2/controller", controller_body(mamdani), "application/json");
      if (res && (res->status == 400 || res->status == 503)) ++refused;
    });
  }
  EXPECT_EQ(teachers_stop(c.port, "r1"), 200);
  for (auto& t : uploads) t.join();
  EXPECT_EQ(refused.load(), 4);
  std::string answer;
  EXPECT_EQ(c.post("/api/robots/r2/controller", controller_body(mamdani), &answer), 400);
  EXPECT_NE(answer.find("resolution"), std::string::npos) << answer;
}

// Item 6: {"kind":"pid","pid":[1e308,1e308,1e308]} was taken, and u became NaN at start.
// Gains outside their documented ranges are refused (control/gain_limits.hpp).
TEST(HostileClient, GainsOutsideTheirRangesAreRefused) {
  Classroom c{"", kToken};
  for (const char* pid : {"[1e308,1e308,1e308]", "[1e6,0,0]", "[5e-324,0,0]", "[-1,0,0]"}) {
    std::string answer;
    EXPECT_EQ(c.post("/api/robots/r2/controller", std::string{"{\"kind\":\"pid\",\"pid\":"} + pid + "}", &answer), 400)
        << pid << ": " << answer;
  }
  for (const char* g : {R"({"ge":1e6,"gr":2,"gu":0.5})", R"({"ge":20,"gr":5e-324,"gu":0.5})",
                        R"({"ge":20,"gr":2,"gu":1e300})", R"({"ge":0,"gr":2,"gu":0.5})"}) {
    std::string answer;
    EXPECT_EQ(c.post("/api/robots/r2/gains", g, &answer), 400) << g << ": " << answer;
  }
  std::string answer;
  EXPECT_EQ(c.post("/api/robots/r2/controller", R"({"kind":"pid","pid":[1.5,0,0.02]})", &answer), 200) << answer;
}

// Item 3: 2 500 ranges of a dashboard file, four at once, made 864 MB answers (RSS 5.6 GB)
// with no token. Every answer is whole now, and /static/ serves the dashboard's own files,
// by exact name, and nothing else.
TEST(HostileClient, StaticFilesAreWholeAndOnlyTheDashboards) {
  Classroom c{"", kToken};
  std::string ranges = "bytes=0-";
  for (int i = 0; i < 2500; ++i) ranges += ",0-";
  const std::string file = "/static/dashboard.js";
  const auto size = std::filesystem::file_size(dashboard_dir() + "/dashboard.js");
  testing::RawClient range{c.port};
  range.send("GET " + file + " HTTP/1.1\r\nHost: x\r\nRange: " + ranges + "\r\nConnection: close\r\n\r\n");
  ASSERT_TRUE(range.wait_closed());
  EXPECT_EQ(range.got.find("HTTP/1.1 200"), 0u) << range.got.substr(0, 300);
  EXPECT_NE(range.got.find("Content-Length: " + std::to_string(size) + "\r\n"), std::string::npos);
  EXPECT_LT(range.got.size(), size + 1024);
  for (const char* path : {"/static/index.html%00.png", "/static/..%2fCMakeLists.txt", "/static/../../etc/passwd",
                           "/static/", "/static/nothing.js"}) {
    testing::RawClient probe{c.port};
    probe.send(std::string{"GET "} + path + " HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
    ASSERT_TRUE(probe.wait_closed());
    const bool refused = probe.got.rfind("HTTP/1.1 400", 0) == 0 || probe.got.rfind("HTTP/1.1 404", 0) == 0;
    EXPECT_TRUE(refused) << path << ": " << probe.got.substr(0, 200);
  }
  auto res = c.client->Get("/static/index.html");
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 200);
}

// Item 4: 1 100 idle connections held every place (38 of 38 stops got 503), with no token.
// A client holds at most 32; past that, its oldest connection without a token goes for
// the new one, so a stop from that same address gets through too.
TEST(HostileClient, IdleConnectionsDoNotKeepOutAStop) {
  // 1 100 connections, as the attack held: past the server's 1 024.
  rlimit files{};
  ::getrlimit(RLIMIT_NOFILE, &files);
  files.rlim_cur = std::max<rlim_t>(files.rlim_cur, std::min<rlim_t>(files.rlim_max, 4096));
  ::setrlimit(RLIMIT_NOFILE, &files);
  if (files.rlim_cur < 2400) GTEST_SKIP() << "this test needs 2 400 descriptors, the hard limit is " << files.rlim_max;
  Classroom c{"", kToken};
  std::vector<std::unique_ptr<testing::RawClient>> idle;
  for (int i = 0; i < 1100; ++i) idle.push_back(std::make_unique<testing::RawClient>(c.port));
  ASSERT_TRUE(c.eventually([&] { return c.api->counters().evicted.load() >= 1000; }));
  EXPECT_LE(c.api->counters().connections.load(), 33u);
  EXPECT_EQ(teachers_stop(c.port, "r1"), 200);
  EXPECT_EQ(teachers_stop(c.port, "r1", "127.0.0.1"), 200);  // the attacker's own address
}

// Item 7: a NUL in a header name was skipped, and the body then ran as a second request
// ("start", with a token of its own).
TEST(HostileClient, ANulInAHeaderIsRefusedNotSmuggled) {
  Classroom c{"", kToken};
  ASSERT_TRUE(c.eventually([&] { return c.get("/api/robots/r2")["state"] == "ready"; }));  // connected, idle
  using namespace std::string_literals;
  const std::string hidden = "POST /api/robots/r2/start HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " + kToken +
                             "\r\nContent-Length: 0\r\n\r\n";
  testing::RawClient raw{c.port};
  raw.send("POST /api/robots/r2/setpoint HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " + kToken +
           "\r\nContent-Length\0: "s + std::to_string(hidden.size()) + "\r\n\r\n" + hidden);
  ASSERT_TRUE(raw.wait_closed());
  EXPECT_EQ(raw.got.find("HTTP/1.1 400"), 0u) << raw.got;
  EXPECT_EQ(raw.got.find("HTTP/1.1 200"), std::string::npos) << raw.got;
  EXPECT_EQ(c.get("/api/robots/r2")["state"], "ready");
}

// Item 2's HTTP side: a body nested past the depth limit is a 400, whatever it is.
TEST(HostileClient, DeeplyNestedJsonIsRefusedBeforeItIsParsed) {
  Classroom c{"", kToken};
  const std::string deep = std::string(5000, '[') + std::string(5000, ']');
  std::string answer;
  EXPECT_EQ(c.post("/api/robots/r1/setpoint", "{\"target_deg\": 10, \"id\": " + deep + "}", &answer), 400);
  EXPECT_NE(answer.find("nested over"), std::string::npos) << answer;
  EXPECT_EQ(json_depth("{\"a\": \"[[[[\", \"b\": [[1]]}"), 3u);
  EXPECT_EQ(json_depth(deep, 32), 33u);
  EXPECT_TRUE(echoable_id(json(7)));
  EXPECT_TRUE(echoable_id(json("abc")));
  EXPECT_FALSE(echoable_id(json(std::string(65, 'a'))));
  EXPECT_FALSE(echoable_id(json::array({1})));
  EXPECT_FALSE(echoable_id(json::object()));
}


// Item 6, behind the checks' back: a robot whose controller commands what is not a motor
// power is faulted with its motors braked, says why, and is not started again by itself
// (the same controller would command the same).
TEST(HostileClient, ARobotWhoseCommandIsNotAMotorPowerStaysFaulted) {
  const std::string log_dir = "/tmp/nxtloop-refused-" + std::to_string(::getpid());
  auto cfg = parse_classroom_config("[server]\nlog_dir = \"" + log_dir +
                                        "\"\n[[robot]]\nname = \"n1\"\nexperiment = \"orientation\"\ntarget_deg = 90\n",
                                    "t.toml");
  ASSERT_TRUE(cfg) << cfg.error();
  auto settings = cfg->robots[0];
  settings.config.controller.kind = ControllerKind::Pid;
  settings.config.controller.spec = "pid";
  settings.config.controller.pid = std::array<double, 3>{1e308, 1e308, 1e308};
  RobotRuntime runtime;
  ClassroomRobot robot{settings, log_dir, &runtime};
  robot.start_thread();
  const auto end = std::chrono::steady_clock::now() + 20s;
  while (robot.snapshot().state != RobotState::Faulted && std::chrono::steady_clock::now() < end) {
    std::this_thread::sleep_for(10ms);
  }
  const auto snap = robot.snapshot();
  ASSERT_EQ(snap.state, RobotState::Faulted);
  EXPECT_NE(snap.last_error.find("not a motor power"), std::string::npos) << snap.last_error;
  EXPECT_TRUE(snap.motors_stopped);
  // A retry would come 0.5 s after the fault: none comes.
  std::this_thread::sleep_for(1500ms);
  EXPECT_EQ(robot.snapshot().state, RobotState::Faulted);
  EXPECT_EQ(robot.metrics().faulted_runs.load(), 1u);
  EXPECT_EQ(robot.metrics().refused_outputs.load(), 1u);
  robot.shut_down();
  std::filesystem::remove_all(log_dir);
}

}  // namespace
}  // namespace nxtloop::daemon
