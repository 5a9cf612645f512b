// SPDX-License-Identifier: GPL-3.0-or-later
// The classroom service: configuration errors, every endpoint and error code, the SSE
// stream, the token, a robot whose link drops reconnecting and resuming.
// Eigen (through the daemon's headers) before httplib.h: <resolv.h>, which httplib pulls in,
// defines a macro `_res` that Eigen uses as a parameter name.
#include "daemon/service/classroom_config.hpp"
#include "daemon/loop/controller_choice.hpp"
#include "daemon/service/classroom_robot.hpp"
#include "daemon/service/http_api.hpp"
#include "daemon/service/http_server.hpp"

#include <gtest/gtest.h>
#include <httplib.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <map>
#include <random>
#include <set>
#include <thread>

#include "sim/stream_server.hpp"
#include "tests/support/classroom_fixture.hpp"
#include "tests/support/raw_http_client.hpp"

namespace nxtloop::daemon {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;

std::string parse_error(const std::string& text) {
  auto c = parse_classroom_config(text, "class.toml");
  return c ? std::string{} : c.error();
}

TEST(ClassroomConfig, ThePhaseBudgetIsReadAndZeroByDefault) {
  auto dflt = parse_classroom_config("[[robot]]\nname = \"a\"\n", "class.toml");
  ASSERT_TRUE(dflt) << dflt.error();
  EXPECT_EQ(dflt->server.phase_budget_us, 0u);  // a thirtieth of the period
  auto set = parse_classroom_config("[server]\nphase_budget_us = 800\n[[robot]]\nname = \"a\"\n", "class.toml");
  ASSERT_TRUE(set) << set.error();
  EXPECT_EQ(set->server.phase_budget_us, 800u);
}

TEST(ClassroomConfig, EachKindOfErrorNamesTheFileAndLine) {
  EXPECT_EQ(parse_error("[[robot]]\nname = \"a\"\ncolour = \"red\"\n"), "class.toml:3: unknown key 'colour' in [[robot]]");
  EXPECT_EQ(parse_error("[[robot]]\nname = \"a\"\ntarget_deg = \"north\"\n"), "class.toml:3: target_deg must be a number");
  EXPECT_EQ(parse_error("[[robot]]\nname = \"a\"\n[[robot]]\nname = \"a\"\n"), "class.toml:4: duplicate robot name 'a'");
  EXPECT_EQ(parse_error("[[robot]]\nname = \"a\"\nbrick = \"serial:/dev/ttyS0\"\n").rfind("class.toml:3: bad brick", 0), 0u);
  EXPECT_EQ(parse_error("[[robot]]\nname = \"a\"\nrate_hz = 5000\n").rfind("class.toml:3: rate_hz must be in", 0), 0u);
  EXPECT_EQ(parse_error("[server]\nlisten = \"0.0.0.0:8080\"\n[[robot]]\nname = \"a\"\n"),
            "class.toml:2: listening on 0.0.0.0 (not loopback) needs a token");
  EXPECT_EQ(parse_error("[server]\nlisten = \"0.0.0.0:8080\"\ntoken = \"s3cret\"\n[[robot]]\nname = \"a\"\n"), "");
  EXPECT_EQ(parse_error("[[robot]]\nname = \"a\"\nexperiment = \"dance\"\n"),
            "class.toml:3: experiment is orientation, path or idle");
  EXPECT_EQ(parse_error("[[robot]]\nname = \"a\"\nwaypoints = [[1, 2, 3]]\n"), "class.toml:3: a waypoint is [x, y] in metres");
  EXPECT_EQ(parse_error("[server]\nlisten = 8080\n"), "class.toml:2: listen must be a string");
  EXPECT_EQ(parse_error("[server]\n"), "class.toml:1: no [[robot]] tables: a classroom needs at least one robot");
  EXPECT_EQ(parse_error("[[robot]]\nname = \"a\"\nname2 = \n").rfind("class.toml:3:", 0), 0u);  // TOML syntax
  EXPECT_EQ(parse_error("[server]\nrobot_loop = \"coroutines\"\n[[robot]]\nname = \"a\"\n"),
            "class.toml:2: robot_loop is \"fibers\" or \"threads\", not 'coroutines'");
  EXPECT_EQ(parse_error("[server]\nrobot_loop_threads = 1.5\n[[robot]]\nname = \"a\"\n"),
            "class.toml:2: robot_loop_threads must be a whole number");
  EXPECT_EQ(parse_error("[server]\nphase_budget_us = 10\n[[robot]]\nname = \"a\"\n"),
            "class.toml:2: phase_budget_us is 0 (a thirtieth of the period) or 25 to 100000");
  EXPECT_EQ(parse_error("[server]\nphase_budget_us = 1.5\n[[robot]]\nname = \"a\"\n"),
            "class.toml:2: phase_budget_us must be a whole number");
  EXPECT_EQ(parse_error("[server]\nrobot_loop_threads = 9\n[[robot]]\nname = \"a\"\n").rfind("class.toml:2: robot_loop_threads must be in", 0), 0u);
}


// Issue 13: robots of one rate on the fiber loop start their cycles on shared wake-ups (one
// deadline grid phase), where a thread per robot wakes twice a cycle each. Counted, on the
// real clock (no time is asserted).
TEST(ClassroomFibers, RobotsOfOneRateShareTheLoopsWakeUps) {
  std::string more;
  for (int i = 3; i <= 16; ++i) {
    more += fmt::format("[[robot]]\nname = \"r{}\"\nexperiment = \"orientation\"\ntarget_deg = {}\nrate_hz = 50\n", i, 10 * i);
  }
  Classroom c{more};
  ASSERT_GT(c.port, 0);
  const auto cycles = [&] {
    std::uint64_t n = 0;
    for (auto& r : c.robots) n += r->metrics().cycles.load();
    return n;
  };
  ASSERT_TRUE(c.eventually([&] {
    int running = 0;
    for (auto& r : c.robots) running += r->snapshot().state == RobotState::Running && r->metrics().cycles > 0;
    return running == 15;  // and r1
  }, 30s));
  const auto w0 = c.runtime->stats().wakeups;
  const auto k0 = cycles();
  ASSERT_TRUE(c.eventually([&] { return cycles() - k0 >= 14 * 50; }, 30s));
  const auto wakeups = c.runtime->stats().wakeups - w0;
  const auto done = cycles() - k0;
  // 14 robots in one phase: about two wake-ups a period of each loop (deadline, replies),
  // 0.14 a robot cycle a loop; a thread each would be 2. (The rows reach the metrics up to 0.5 s
  // late, so the count of cycles is low: the ratio errs high.)
  EXPECT_LT(static_cast<double>(wakeups) / static_cast<double>(done), 1.0) << wakeups << " wake-ups, " << done << " cycles";
  EXPECT_EQ(c.runtime->grid.occupancy(std::chrono::milliseconds{20})[0], 14u);
  EXPECT_EQ(c.runtime->stats().fibers, 15u);  // r1 too, at its own rate; r2 is idle
  auto metrics = c.client->Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_NE(metrics->body.find("nxtloop_fiber_loop_fibers 15\n"), std::string::npos);
  EXPECT_NE(metrics->body.find("nxtloop_fiber_loop_wakeups_total "), std::string::npos);
  EXPECT_NE(metrics->body.find("nxtloop_fiber_loop_timer_lateness_ms_bucket{le=\"+Inf\"} "), std::string::npos);
  EXPECT_NE(metrics->body.find("nxtloop_telemetry_drain_wakeups_total "), std::string::npos);
}

// Robots over a real stream link (TCP to an emulated brick served in real time, as nxtemu
// serves one) run on the fiber loop too: their replies wake the loop's epoll, not a thread
// of their own.
TEST(ClassroomFibers, RobotsOverTcpRunOnTheLoopBesideEmulatedOnes) {
  struct Served {
    sim::EmulatedBrick brick{sim::RobotConfig{}, 7};
    sim::BrickServer server{brick, sim::LinkLatency::usb(), sim::FaultPlan{}, 7, "tcp"};
    Result<sim::TcpEndpoint, std::string> endpoint = sim::TcpEndpoint::listen("127.0.0.1", 0);
    std::atomic<bool> stop{false};
    std::thread thread;
  };
  std::vector<std::unique_ptr<Served>> served;
  std::string more;
  for (int i = 0; i < 2; ++i) {
    auto s = std::make_unique<Served>();
    ASSERT_TRUE(s->endpoint.ok()) << s->endpoint.error();
    more += fmt::format("[[robot]]\nname = \"t{}\"\nbrick = \"tcp:{}\"\nexperiment = \"orientation\"\n"
                        "target_deg = 45\nrate_hz = 20\nmode = \"direct\"\n", i, s->endpoint->address());
    s->thread = std::thread{[p = s.get()] {
      protocol::SteadyClock clock;
      sim::serve_tcp(p->server, *p->endpoint, clock, p->stop);
    }};
    served.push_back(std::move(s));
  }
  {
    Classroom c{more};
    ASSERT_GT(c.port, 0);
    ASSERT_TRUE(c.eventually([&] {
      return c.robots[2]->metrics().cycles.load() > 20 && c.robots[3]->metrics().cycles.load() > 20;
    }, 30s));
    EXPECT_EQ(c.get("/api/robots/t0")["state"], "running");
    EXPECT_EQ(c.get("/api/robots/t1")["state"], "running");
    EXPECT_EQ(c.runtime->stats().fibers, 3u);  // r1 (emulated in process), t0, t1
    EXPECT_EQ(c.runtime->grid.occupancy(std::chrono::milliseconds{50})[0], 2u);
  }
  for (auto& s : served) {
    s->stop = true;
    s->thread.join();
  }
}

TEST(ClassroomThreads, RobotsRunOnThreadsOfTheirOwnWhenAskedTo) {
  Classroom c{"", "", /*fibers=*/false};
  ASSERT_GT(c.port, 0);
  ASSERT_TRUE(c.eventually([&] { return c.robots[0]->metrics().cycles.load() > 20; }));
  EXPECT_EQ(c.get("/api/robots/r1")["state"], "running");
}

TEST(ClassroomApi, ListsEveryRobotWithItsStateAndTelemetry) {
  Classroom c;
  ASSERT_GT(c.port, 0);
  ASSERT_TRUE(c.eventually([&] { return c.get("/api/robots/r1")["telemetry"].is_object(); }));
  auto all = c.get("/api/robots");
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[0]["name"], "r1");
  EXPECT_EQ(all[0]["state"], "running");
  EXPECT_EQ(all[0]["experiment"], "orientation");
  EXPECT_EQ(all[0]["target_deg"], 90.0);
  EXPECT_GT(all[0]["battery_mv"].get<int>(), 6000);  // read at set-up: the emulated brick's 9 V, sagging
  EXPECT_EQ(all[1]["state"], "ready");
  for (const char* key : {"t_s", "heading_deg", "target_deg", "error_deg", "power_a", "power_b", "x_m", "y_m", "state"}) {
    EXPECT_TRUE(all[0]["telemetry"].contains(key)) << key;
  }
  EXPECT_EQ(c.get("/api/robots/nobody", 404)["error"], "no robot named 'nobody'");
  c.get("/api/nothing", 404);
}

TEST(ClassroomApi, SetpointGainsStartAndStop) {
  Classroom c;
  EXPECT_EQ(c.post("/api/robots/r2/setpoint", R"({"target_deg": 45})"), 200);
  EXPECT_EQ(c.get("/api/robots/r2")["target_deg"], 45.0);
  EXPECT_EQ(c.post("/api/robots/r2/gains", R"({"ge": 10, "gr": 1, "gu": 0.4})"), 200);
  EXPECT_EQ(c.get("/api/robots/r2")["gains"]["ge"], 10.0);
  EXPECT_EQ(c.post("/api/robots/r2/start", ""), 200);
  ASSERT_TRUE(c.eventually([&] { return c.get("/api/robots/r2")["state"] == "running"; }));
  EXPECT_EQ(c.post("/api/robots/r2/setpoint", R"({"waypoints": [[0.3, 0], [0.3, 0.3]]})"), 200);
  ASSERT_TRUE(c.eventually([&] { return c.get("/api/robots/r2")["experiment"] == "path"; }));
  EXPECT_EQ(c.post("/api/robots/r2/stop", ""), 200);
  ASSERT_TRUE(c.eventually([&] { return c.get("/api/robots/r2")["state"] == "stopped"; }));
  EXPECT_EQ(c.post("/api/robots/ghost/start", ""), 404);
}

TEST(ClassroomApi, RejectedRequestsAre400AndChangeNothing) {
  Classroom c;
  std::string body;
  EXPECT_EQ(c.post("/api/robots/r2/setpoint", "{not json", &body), 400);
  EXPECT_NE(body.find("JSON object"), std::string::npos);
  EXPECT_EQ(c.post("/api/robots/r2/setpoint", R"({"target_deg": "east"})"), 400);
  EXPECT_EQ(c.post("/api/robots/r2/setpoint", R"({"target_deg": 361})"), 400);
  EXPECT_EQ(c.post("/api/robots/r2/setpoint", R"({"waypoints": [[1]]})"), 400);
  EXPECT_EQ(c.post("/api/robots/r2/setpoint", R"({})"), 400);
  EXPECT_EQ(c.post("/api/robots/r2/gains", R"({"ge": 1, "gr": 1})"), 400);
  EXPECT_EQ(c.post("/api/robots/r2/gains", R"([1, 2, 3])"), 400);
  const auto r2 = c.get("/api/robots/r2");
  EXPECT_EQ(r2["target_deg"], 90.0);  // the default, untouched
  EXPECT_EQ(r2["experiment"], "idle");
  EXPECT_EQ(c.post("/api/robots/r2/setpoint", std::string(20000, ' ')), 413);
}

// The controller: in the configuration (a file relative to it), through the API with the
// same checks as --controller, in the robot's JSON, and its surface as a PNG.
TEST(ClassroomConfig, TheControllerKeys) {
  const std::string examples = NXTLOOP_EXAMPLES_DIR "/controllers";
  auto cfg = parse_classroom_config("[[robot]]\nname = \"a\"\ncontroller = \"pd9.fll\"\n[[robot]]\nname = \"b\"\n"
                                    "controller = \"pid\"\npid = [1.5, 0, 0.02]\n",
                                    examples + "/class.toml");
  ASSERT_TRUE(cfg.ok()) << cfg.error();
  EXPECT_EQ(cfg->robots[0].config.controller.kind, ControllerKind::Fll);
  EXPECT_EQ(cfg->robots[0].config.controller.file->rules(), 9);
  EXPECT_EQ(cfg->robots[1].config.controller.kind, ControllerKind::Pid);
  EXPECT_EQ((*cfg->robots[1].config.controller.pid)[0], 1.5);
  EXPECT_EQ(parse_error("[[robot]]\nname = \"a\"\ncontroller = \"pd\"\n"),
            "class.toml:3: controller: --controller \"pd\": expected fuzzy-pd, pid, or a fuzzy system in a file ending "
            ".fll or .fis");
  EXPECT_EQ(parse_error("[[robot]]\nname = \"a\"\npid = [1, 2, 3]\n"), "class.toml:3: pid goes with controller = \"pid\"");
  EXPECT_EQ(parse_error("[[robot]]\nname = \"a\"\ncontroller = \"pid\"\npid = [1, 2]\n"),
            "class.toml:4: pid is [KP, KI, KD], three finite numbers");
  EXPECT_EQ(parse_error("[[robot]]\nname = \"a\"\ncontroller = \"none.fll\"\n")
                .rfind("class.toml:3: controller: none.fll: cannot read it", 0),
            0u);
}

// Bluetooth robots by adapter: at most 7 on one (a piconet), the default counted as hci0.
std::string bt_robots(int n, const std::string& adapter_line, int first = 0) {
  std::string s;
  for (int i = first; i < first + n; ++i) {
    s += fmt::format("[[robot]]\nname = \"b{}\"\nbrick = \"bt:00:16:53:00:00:{:02X}\"\n{}", i, i, adapter_line);
  }
  return s;
}

TEST(ClassroomConfig, AtMostSevenBluetoothRobotsAnAdapter) {
  EXPECT_EQ(parse_error(bt_robots(7, "")), "");
  EXPECT_EQ(parse_error(bt_robots(7, "") + bt_robots(7, "adapter = \"hci1\"\n", 7)), "");
  // The 8th on the default adapter: its brick line (robot 8 starts at line 22).
  EXPECT_EQ(parse_error(bt_robots(8, "")),
            "class.toml:24: robot 'b7' would be Bluetooth robot number 8 on adapter hci0 (the default): one adapter "
            "holds at most 7 connections (a piconet); give it another (adapter = \"hci1\", or brick = "
            "\"bt:hci1/00:16:53:00:00:07\")");
  // hci0 named and the default are one adapter; bt:hci1/... and adapter = "hci1" are one too.
  EXPECT_NE(parse_error(bt_robots(4, "") + bt_robots(4, "adapter = \"hci0\"\n", 4)), "");
  std::string mixed = bt_robots(4, "adapter = \"HCI1\"\n");
  for (int i = 4; i < 8; ++i) mixed += fmt::format("[[robot]]\nname = \"b{}\"\nbrick = \"bt:hci1/00:16:53:00:00:{:02X}\"\n", i, i);
  EXPECT_NE(parse_error(mixed).find("number 8 on adapter hci1"), std::string::npos) << parse_error(mixed);
  // Wrong uses of the key.
  EXPECT_EQ(parse_error("[[robot]]\nname = \"a\"\nadapter = \"hci1\"\n"),
            "class.toml:3: adapter goes with a Bluetooth brick (brick = \"bt:ADDRESS\")");
  EXPECT_EQ(parse_error("[[robot]]\nname = \"a\"\nbrick = \"bt:00:16:53:00:00:01\"\nadapter = \"wlan0\"\n"),
            "class.toml:4: an adapter is hciN or its address, e.g. adapter = \"hci1\"");
  EXPECT_EQ(parse_error("[[robot]]\nname = \"a\"\nbrick = \"bt:hci2/00:16:53:00:00:01\"\nadapter = \"hci1\"\n"),
            "class.toml:4: adapter \"hci1\" and the brick's \"hci2\" differ");
  auto cfg = parse_classroom_config("[[robot]]\nname = \"a\"\nbrick = \"bt:00:16:53:00:00:01\"\nadapter = \"hci3\"\n", "c.toml");
  ASSERT_TRUE(cfg.ok()) << cfg.error();
  EXPECT_EQ(cfg->robots[0].brick, "bt:hci3/00:16:53:00:00:01");
}

TEST(ClassroomApi, TheControllerIsShownAndSetWithTheSameChecks) {
  Classroom c;
  auto r2 = c.get("/api/robots/r2");
  EXPECT_EQ(r2["controller"]["name"], "fuzzy-pd");
  EXPECT_EQ(r2["controller"]["kind"], "fuzzy-pd");
  const std::string surface = r2["controller"]["surface"];
  EXPECT_EQ(surface.rfind("/api/robots/r2/surface.png?v=", 0), 0u) << surface;
  EXPECT_EQ(c.post("/api/robots/r2/controller", R"({"kind": "pid", "pid": [2, 0, 0.1]})"), 200);
  r2 = c.get("/api/robots/r2");
  EXPECT_EQ(r2["controller"]["kind"], "pid");
  EXPECT_EQ(r2["controller"]["description"], "pid (KP 2, KI 0, KD 0.1)");
  std::ifstream in{NXTLOOP_EXAMPLES_DIR "/controllers/pd9.fll"};
  std::stringstream text;
  text << in.rdbuf();
  EXPECT_EQ(c.post("/api/robots/r2/controller", json{{"kind", "fll"}, {"name", "mine.fll"}, {"text", text.str()}}.dump()), 200);
  r2 = c.get("/api/robots/r2");
  EXPECT_EQ(r2["controller"]["name"], "mine.fll");
  EXPECT_EQ(r2["controller"]["kind"], "fll");
  // The surface's address follows the file's text: the same name, another text, another one.
  const std::string first = r2["controller"]["surface"];
  std::string edited = text.str();
  edited.replace(edited.find("Constant 30"), 11, "Constant 35");
  EXPECT_EQ(c.post("/api/robots/r2/controller", json{{"kind", "fll"}, {"name", "mine.fll"}, {"text", edited}}.dump()), 200);
  EXPECT_NE(c.get("/api/robots/r2")["controller"]["surface"], first);
  // A broken file: 400, the line, and nothing changed.
  std::string broken = text.str(), body;
  broken.replace(broken.find("InputVariable: rate"), 19, "InputVariable: speed");
  EXPECT_EQ(c.post("/api/robots/r2/controller", json{{"kind", "fll"}, {"name", "bad.fll"}, {"text", broken}}.dump(), &body), 400);
  EXPECT_EQ(json::parse(body)["error"], "bad.fll:24: input 'speed' is not one nxtloop feeds: a controller has two inputs, "
                                        "error and rate, and one output");
  EXPECT_EQ(c.post("/api/robots/r2/controller", R"({"kind": "matlab"})"), 400);
  EXPECT_EQ(c.post("/api/robots/r2/controller", R"({"kind": "fll", "name": "x.fis", "text": ""})"), 400);
  EXPECT_EQ(c.post("/api/robots/r2/controller", R"({"kind": "pid", "pid": [1, 2]})"), 400);
  EXPECT_EQ(c.get("/api/robots/r2")["controller"]["name"], "mine.fll");
  // The surface, drawn by nxtloop surface's script.
  auto png = c.client->Get(c.get("/api/robots/r2")["controller"]["surface"].get<std::string>());
  ASSERT_TRUE(png);
  ASSERT_EQ(png->status, 200) << png->body;
  EXPECT_EQ(png->get_header_value("Content-Type"), "image/png");
  EXPECT_EQ(png->body.substr(1, 3), "PNG");
  // A running robot restarts with its new controller (a new run, a new CSV) and runs on.
  ASSERT_TRUE(c.eventually([&] { return c.get("/api/robots/r1")["telemetry"].is_object(); }));
  const auto before = c.get("/api/robots/r1")["csv"].get<std::string>();
  EXPECT_EQ(c.post("/api/robots/r1/controller", json{{"kind", "fll"}, {"name", "Mine.FLL"}, {"text", text.str()}}.dump()), 200);
  ASSERT_TRUE(c.eventually([&] {
    auto r1 = c.get("/api/robots/r1");
    return r1["controller"]["name"] == "Mine.FLL" && r1["state"] == "running" && r1["csv"] != before &&
           r1["telemetry"].is_object();
  }));
}

// Appends a chunk of a Server-Sent Event stream to buffer and hands each whole "data:" event
// to on_event as JSON (other events, comments and keep-alives, are passed over).
template <class OnEvent>
void for_each_event(std::string& buffer, const char* data, std::size_t n, OnEvent on_event) {
  buffer.append(data, n);
  std::size_t at = 0;
  while ((at = buffer.find("\n\n")) != std::string::npos) {
    const auto event = buffer.substr(0, at);
    buffer.erase(0, at + 2);
    if (event.rfind("data: ", 0) == 0) on_event(json::parse(event.substr(6), nullptr, false));
  }
}

TEST(ClassroomApi, TelemetryStreamsAsServerSentEventsEverySample) {
  Classroom c;
  int events = 0;
  std::vector<std::uint64_t> cycles;
  std::string buffer;
  auto res = c.client->Get("/api/robots/r1/telemetry", [&](const char* data, std::size_t n) {
    for_each_event(buffer, data, n, [&](const json& j) {
      EXPECT_TRUE(j.contains("error_deg") && j.contains("state") && j.contains("unix_s"));
      cycles.push_back(j.value("cycle", std::uint64_t{0}));
      ++events;
    });
    return events < 40;  // then hang up
  });
  EXPECT_GE(events, 40);
  // Every sample, in order: each event the next cycle (one run: r1 is not restarted here).
  for (std::size_t i = 1; i < cycles.size(); ++i) EXPECT_EQ(cycles[i], cycles[i - 1] + 1) << i;
}

// Every robot's samples on one stream (the dashboard's one connection), with the token.
TEST(ClassroomApi, OneStreamCarriesEveryRobotsSamples) {
  Classroom c{"[[robot]]\nname = \"r3\"\nexperiment = \"path\"\nwaypoints = [[1, 0]]\n", "s3cret"};
  std::map<std::string, std::vector<std::uint64_t>> cycles;
  std::string buffer;
  auto res = c.client->Get("/api/telemetry", [&](const char* data, std::size_t n) {
    for_each_event(buffer, data, n, [&](const json& j) {
      cycles[j.value("robot", std::string{})].push_back(j.value("cycle", std::uint64_t{0}));
    });
    return cycles["r1"].size() < 20 || cycles["r3"].size() < 20;
  });
  EXPECT_GE(cycles["r1"].size(), 20u);
  EXPECT_GE(cycles["r3"].size(), 20u);
  EXPECT_EQ(cycles.count("r2"), 0u);  // idle: no samples
  for (const auto& [robot, seen] : cycles) {
    for (std::size_t i = 1; i < seen.size(); ++i) EXPECT_EQ(seen[i], seen[i - 1] + 1) << robot << " " << i;
  }
  httplib::Client anonymous{"127.0.0.1", c.port};
  auto refused = anonymous.Get("/api/telemetry");
  ASSERT_TRUE(refused);
  EXPECT_EQ(refused->status, 401);
  EXPECT_EQ(anonymous.Get("/api/config")->status, 200);  // no secret in it: the page reads it first
}

TEST(ClassroomApi, MetricsInPrometheusText) {
  Classroom c;
  ASSERT_TRUE(c.eventually([&] { return c.robots[0]->metrics().cycles > 5; }));
  auto res = c.client->Get("/metrics");
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 200);
  for (const char* s : {"# TYPE nxtloop_cycles_total counter", "nxtloop_cycles_total{robot=\"r1\"}",
                        "nxtloop_late_cycles_total{robot=\"r2\"} 0", "nxtloop_replies_total", "nxtloop_link_errors_total",
                        "nxtloop_reconnects_total", "nxtloop_cycle_lateness_ms_bucket{robot=\"r1\",le=\"+Inf\"}"}) {
    EXPECT_NE(res->body.find(s), std::string::npos) << s;
  }
}

TEST(ClassroomApi, TheTokenIsEnforced) {
  Classroom c{"", "s3cret"};
  c.get("/api/robots", 200);
  httplib::Client anonymous{"127.0.0.1", c.port};
  auto res = anonymous.Get("/api/robots");
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 401);
  anonymous.set_bearer_token_auth("s3cre7");
  EXPECT_EQ(anonymous.Get("/metrics")->status, 401);
  // A stream asks for the token too, before it opens.
  testing::RawClient stream{c.port};
  stream.send("GET /api/robots/r1/telemetry HTTP/1.1\r\nAuthorization: Bearer wrong\r\n\r\n");
  ASSERT_TRUE(stream.wait_closed());
  EXPECT_EQ(stream.got.find("HTTP/1.1 401"), 0u) << stream.got;
  testing::RawClient good{c.port};
  good.send("GET /api/robots/r1/telemetry HTTP/1.1\r\nAuthorization: Bearer s3cret\r\n\r\n");
  EXPECT_NE(good.read_until("data: ").find("data: {"), std::string::npos) << good.got;
  EXPECT_TRUE(constant_time_equal("abc", "abc"));
  EXPECT_FALSE(constant_time_equal("abc", "abd"));
  EXPECT_FALSE(constant_time_equal("abc", "abcd"));
}

TEST(ClassroomRobot, ShuttingDownStopsEveryRunningRobotsMotors) {
  Classroom c{"[[robot]]\nname = \"r3\"\nexperiment = \"path\"\nwaypoints = [[5, 5]]\n"};
  ASSERT_TRUE(c.eventually([&] { return c.robots[0]->metrics().cycles > 5 && c.robots[2]->metrics().cycles > 5; }));
  for (auto& r : c.robots) r->shut_down();  // what SIGTERM does in nxtloopd
  EXPECT_TRUE(c.robots[0]->snapshot().motors_stopped);
  EXPECT_TRUE(c.robots[2]->snapshot().motors_stopped);
  EXPECT_EQ(c.robots[0]->snapshot().state, RobotState::Stopped);
}

TEST(ClassroomRobot, ARobotWhoseLinkDropsReconnectsAndResumes) {
  Classroom c{"[[robot]]\nname = \"flaky\"\nexperiment = \"orientation\"\ntarget_deg = 30\nemu_drop_after_telegrams = 60\n"};
  auto& flaky = *c.robots[2];
  ASSERT_TRUE(c.eventually([&] { return flaky.metrics().reconnects >= 1; }, 20s));
  const auto before = flaky.metrics().cycles.load();
  ASSERT_TRUE(c.eventually([&] { return flaky.metrics().cycles > before + 10; }, 20s));
  EXPECT_EQ(c.get("/api/robots/flaky")["state"], "running");
}

// A robot with the brick helper: uploaded to its emulated brick over a stream model (5 ms a
// reply), then 0 replies a cycle; the API says which mode and why; shutting down stops it.
TEST(ClassroomRobot, ARobotWithTheBrickHelper) {
#ifndef NXTLOOP_WITH_HELPER
  GTEST_SKIP() << "built with NXTLOOP_BRICK_HELPER=OFF: no helper file";
#endif
  Classroom c{"[[robot]]\nname = \"h\"\nexperiment = \"orientation\"\ntarget_deg = 45\nemu_latency = \"5:0\"\n"
              "mode = \"helper\"\n"};
  auto& h = *c.robots[2];
  ASSERT_TRUE(c.eventually([&] { return h.metrics().cycles > 50; }, 30s)) << h.snapshot().last_error;
  auto robot = c.get("/api/robots/h");
  EXPECT_EQ(robot["mode"], "helper");
  EXPECT_NE(robot["mode_note"].get<std::string>().find("helper nxtloop_h1.rxe"), std::string::npos) << robot.dump();
  EXPECT_EQ(robot["telemetry"]["replies"], 0) << robot.dump();
  // New settings restart the run and keep the helper running (no STOPPROGRAM, which would
  // close a Bluetooth stream): the next set-up reuses it.
  ASSERT_EQ(c.post("/api/robots/h/setpoint", R"({"target_deg": 120})"), 200);
  ASSERT_TRUE(c.eventually([&] {
    return c.get("/api/robots/h")["mode_note"].get<std::string>().find("reused") != std::string::npos;
  }, 20s)) << c.get("/api/robots/h").dump();
  h.shut_down();
  EXPECT_TRUE(h.snapshot().motors_stopped);
  EXPECT_EQ(c.get("/api/robots/r1")["mode"], "auto");
}

// Numbers that are not finite (TOML's inf and nan literals), and the rate and law keys.
TEST(ClassroomConfig, InfinitiesNanAndBadRatesOrLawsNameTheFileAndLine) {
  const std::string robot = "[[robot]]\nname = \"a\"\n";
  EXPECT_EQ(parse_error(robot + "target_deg = inf\n"),
            "class.toml:3: target_deg must be a finite number, not inf");
  EXPECT_EQ(parse_error(robot + "target_deg = nan\n"),
            "class.toml:3: target_deg must be a finite number, not nan");
  EXPECT_EQ(parse_error(robot + "kp = -inf\n"),
            "class.toml:3: kp must be a finite number, not -inf");
  EXPECT_EQ(parse_error(robot + "seed = nan\n"),
            "class.toml:3: seed must be a finite number, not nan");
  EXPECT_EQ(parse_error(robot + "gains = [20, inf, 0.5]\n"),
            "class.toml:3: gains are [Ge, Gr, Gu], three finite numbers");
  EXPECT_EQ(parse_error(robot + "waypoints = [[1, nan]]\n"),
            "class.toml:3: a waypoint's x and y must be finite numbers");
  EXPECT_EQ(parse_error(robot + "waypoints = [[1, 1e300]]\n"),
            "class.toml:3: waypoints are within 100 m");
  EXPECT_EQ(parse_error(robot + "rate_hz = inf\n"),
            "class.toml:3: rate_hz must be in (0, 200] Hz, or \"auto\", not inf");
  EXPECT_EQ(parse_error(robot + "rate_hz = nan\n"),
            "class.toml:3: rate_hz must be in (0, 200] Hz, or \"auto\", not nan");
  EXPECT_EQ(parse_error(robot + "rate_hz = 0\n"),
            "class.toml:3: rate_hz must be in (0, 200] Hz, or \"auto\", not 0");
  EXPECT_EQ(parse_error(robot + "rate_hz = 200.5\n"),
            "class.toml:3: rate_hz must be in (0, 200] Hz, or \"auto\", not 200.5");
  EXPECT_EQ(parse_error(robot + "rate_hz = \"fast\"\n"),
            "class.toml:3: rate_hz must be \"auto\" or a number of Hz in (0, 200], not \"fast\"");
  EXPECT_EQ(parse_error(robot + "law = \"pid\"\n"),
            "class.toml:3: law is \"paper\" or \"compensated\", not \"pid\"");
  EXPECT_EQ(parse_error(robot + "law = 1\n"), "class.toml:3: law must be a string");

  auto c = parse_classroom_config(
      robot +
          "[[robot]]\nname = \"b\"\nrate_hz = 20\nlaw = \"paper\"\n"
          "[[robot]]\nname = \"c\"\nrate_hz = \"auto\"\nlaw = \"compensated\"\n",
      "class.toml");
  ASSERT_TRUE(c.ok()) << c.error();
  EXPECT_TRUE(c->robots[0].config.rate_auto);  // the defaults: auto, compensated
  EXPECT_EQ(c->robots[0].config.law, ControlLaw::Compensated);
  EXPECT_FALSE(c->robots[1].config.rate_auto);
  EXPECT_EQ(c->robots[1].config.rate_hz, 20.0);
  EXPECT_EQ(c->robots[1].config.law, ControlLaw::Paper);
  EXPECT_TRUE(c->robots[2].config.rate_auto);
  EXPECT_EQ(c->robots[2].config.law, ControlLaw::Compensated);
}

// The gains' ranges (control/gain_limits.hpp), in the robot's law's units; the PID's.
TEST(ClassroomConfig, GainsOutsideTheirRangesNameTheFileAndLine) {
  const std::string robot = "[[robot]]\nname = \"a\"\n";
  EXPECT_EQ(parse_error(robot + "gains = [20, 50, 0.3]\n"),
            "class.toml:3: gains: Gr = 50 is outside its range: expected 0, or 1e-06 to 10 (per degree a second, the "
            "compensated law)");
  EXPECT_EQ(parse_error(robot + "law = \"paper\"\ngains = [20, 50, 0.5]\n"), "");
  EXPECT_EQ(parse_error(robot + "law = \"paper\"\ngains = [20, 2000, 0.5]\n"),
            "class.toml:4: gains: Gr = 2000 is outside its range: expected 0, or 1e-06 to 1000 (per degree a sample, "
            "the paper's law)");
  EXPECT_EQ(parse_error(robot + "gains = [1e308, 0.3, 0.3]\n"),
            "class.toml:3: gains: Ge = 1e+308 is outside its range: expected 0.01 to 1000");
  EXPECT_EQ(parse_error(robot + "gains = [20, 0.3, -0.3]\n"),
            "class.toml:3: gains: Gu = -0.3 is outside its range: expected 0.001 to 100");
  EXPECT_EQ(parse_error(robot + "experiment = \"path\"\ngains = [4.7, 0.00025, 1.01]\n"), "");
  EXPECT_EQ(parse_error(robot + "law = \"paper\"\nexperiment = \"path\"\ngains = [4.7, 0.025, 1.01]\n"), "");
  EXPECT_EQ(parse_error(robot + "controller = \"pid\"\npid = [1e308, 1e308, 1e308]\n"),
            "class.toml:4: pid: KP = 1e+308 is outside its range: expected 0, or 1e-06 to 1000");
  EXPECT_EQ(parse_error(robot + "controller = \"pid\"\npid = [1e6, 0, 5e-324]\n"),
            "class.toml:4: pid: KP = 1000000 is outside its range: expected 0, or 1e-06 to 1000");
  EXPECT_EQ(parse_error(robot + "controller = \"pid\"\npid = [1000, 0, 1e-6]\n"), "");
}

// The mode key: auto (the default), direct or helper; the helper's file from [server].
TEST(ClassroomConfig, TheModeKeyAndTheHelpersFile) {
  const std::string robot = "[[robot]]\nname = \"a\"\n";
  EXPECT_EQ(parse_error(robot + "mode = \"fast\"\n"),
            "class.toml:3: mode is \"auto\", \"direct\" or \"helper\", not \"fast\"");
  EXPECT_EQ(parse_error(robot + "helper_watchdog_ms = 10\n"),
            "class.toml:3: helper_watchdog_ms must be in [50, 10000], not 10");
  const std::string missing = "[server]\nhelper_file = \"/nonexistent/h.rxe\"\n";
  const auto e = parse_error(missing + robot + "mode = \"helper\"\n");
  EXPECT_EQ(e.rfind("class.toml:5: mode \"helper\": the brick helper file is not readable", 0), 0u) << e;
#ifndef NXTLOOP_WITH_HELPER
  GTEST_SKIP() << "built with NXTLOOP_BRICK_HELPER=OFF: no helper file for the rest";
#endif
  auto c = parse_classroom_config(robot + "[[robot]]\nname = \"b\"\nmode = \"direct\"\n"
                                          "[[robot]]\nname = \"c\"\nmode = \"helper\"\nhelper_watchdog_ms = 400\n",
                                  "class.toml");
  ASSERT_TRUE(c.ok()) << c.error();
  EXPECT_EQ(c->robots[0].config.mode, LinkMode::Auto);
  EXPECT_FALSE(c->robots[0].config.helper_rxe.empty());  // the one built with nxtloopd
  EXPECT_EQ(c->robots[1].config.mode, LinkMode::Direct);
  EXPECT_TRUE(c->robots[1].config.helper_rxe.empty());
  EXPECT_EQ(c->robots[2].config.mode, LinkMode::Helper);
  EXPECT_EQ(c->robots[2].config.helper_watchdog_ms, 400.0);
}

// JSON has no NaN or infinity, but 1e309 parses to infinity: 400, and nothing changes.
TEST(ClassroomApi, NumbersTooLargeForADoubleAre400) {
  Classroom c{"[[robot]]\nname = \"r3\"\nexperiment = \"idle\"\nrate_hz = 20\nlaw = \"paper\"\n"};
  std::string body;
  EXPECT_EQ(c.post("/api/robots/r2/setpoint", R"({"target_deg": 1e309})", &body), 400);
  EXPECT_NE(body.find("number overflow"), std::string::npos) << body;
  EXPECT_EQ(c.post("/api/robots/r2/setpoint", R"({"target_deg": -1e309})"), 400);
  EXPECT_EQ(c.post("/api/robots/r2/setpoint", R"({"target_deg": NaN})"), 400);
  EXPECT_EQ(c.post("/api/robots/r2/setpoint", "{\"target_deg\": \xff}"),
            400);  // quoted in the message
  EXPECT_EQ(c.post("/api/robots/r2/setpoint", R"({"waypoints": [[1e309, 0]]})"), 400);
  EXPECT_EQ(c.post("/api/robots/r2/setpoint", R"({"waypoints": [[0.5, 0], [0, -1e309]]})"), 400);
  EXPECT_EQ(c.post("/api/robots/r2/gains", R"({"ge": 1e309, "gr": 1, "gu": 1})"), 400);
  EXPECT_EQ(c.post("/api/robots/r2/gains", R"({"ge": 1, "gr": 1, "gu": -1e309})"), 400);
  const auto r2 = c.get("/api/robots/r2");
  EXPECT_EQ(r2["target_deg"], 90.0);
  EXPECT_EQ(r2["experiment"], "idle");
  EXPECT_EQ(r2["gains"]["ge"], 20.0);
  // The robot's rate and law are shown: the number in use, whether it is probed, the law.
  EXPECT_TRUE(r2["rate_hz"].is_number());
  EXPECT_EQ(r2["rate_auto"], true);
  EXPECT_EQ(r2["law"], "compensated");
  const auto r3 = c.get("/api/robots/r3");
  EXPECT_EQ(r3["rate_hz"], 20.0);
  EXPECT_EQ(r3["rate_auto"], false);
  EXPECT_EQ(r3["law"], "paper");
}

}  // namespace
}  // namespace nxtloop::daemon

namespace nxtloop::daemon {
namespace {

// A robot's rows reach the API as often as someone looks: a telemetry stream open, 20 a
// second; polled (the dashboard), five; nobody, one (each is a wake-up of its writer).
TEST(ClassroomRobot, RowsAreAsFreshAsTheirWatchersNeed) {
  RobotSettings s;
  s.name = "solo";
  ClassroomRobot robot{s, ::testing::TempDir()};
  EXPECT_EQ(robot.wake_interval_now(), ClassroomRobot::kUnwatchedWakeSeconds);
  robot.note_polled();
  EXPECT_EQ(robot.wake_interval_now(), ClassroomRobot::kPolledWakeSeconds);
  robot.add_viewer();
  EXPECT_EQ(robot.wake_interval_now(), ClassroomRobot::kStreamWakeSeconds);
  robot.remove_viewer();
  EXPECT_EQ(robot.wake_interval_now(), ClassroomRobot::kPolledWakeSeconds);
  EXPECT_LT(ClassroomRobot::kStreamWakeSeconds, ClassroomRobot::kPolledWakeSeconds);
  EXPECT_LT(ClassroomRobot::kPolledWakeSeconds, ClassroomRobot::kUnwatchedWakeSeconds);
}

}  // namespace
}  // namespace nxtloop::daemon

namespace nxtloop::daemon {
namespace {

// Issue 16: a teacher's stop gets through with every stream slot taken and the API polled.
TEST(ClassroomApi, AStopIsAnsweredAndTheMotorsStoppedWithEveryStreamOpen) {
  Classroom c;
  ASSERT_TRUE(c.eventually([&] { return c.get("/api/robots/r1")["state"] == "running"; }));
  std::vector<std::unique_ptr<testing::RawClient>> streams;
  std::vector<std::string> from;  // 16 clients (a client holds at most 32 connections)
  for (int i = 0; i < 16; ++i) from.push_back("127.0.1." + std::to_string(10 + i));
  for (int i = 0; i < 256; ++i) {
    streams.push_back(std::make_unique<testing::RawClient>(c.port, from[i % 16].c_str()));
    streams.back()->send("GET /api/robots/r1/telemetry HTTP/1.1\r\nHost: x\r\n\r\n");
  }
  for (auto& s : streams) ASSERT_NE(s->read_until("data: {").find("data: {"), std::string::npos) << s->got;
  EXPECT_EQ(c.api->counters().streams.load(), 256u);
  // The 257th: 503 with Retry-After.
  testing::RawClient extra{c.port};
  extra.send("GET /api/robots/r1/telemetry HTTP/1.1\r\n\r\n");
  ASSERT_TRUE(extra.wait_closed());
  EXPECT_EQ(extra.got.find("HTTP/1.1 503"), 0u) << extra.got;
  EXPECT_NE(extra.got.find("Retry-After:"), std::string::npos);
  // Polled hard from two other clients while the stop is sent.
  std::atomic<bool> polling{true};
  std::atomic<int> polls{0};
  std::vector<std::thread> pollers;
  for (int p = 0; p < 2; ++p) {
    pollers.emplace_back([&] {
      httplib::Client client{"127.0.0.1", c.port};
      while (polling) {
        if (auto res = client.Get("/api/robots"); res && res->status == 200) ++polls;
      }
    });
  }
  // The pollers are joined however the test ends (an ASSERT's return would leave them running).
  struct Joiner {
    std::atomic<bool>& polling;
    std::vector<std::thread>& threads;
    ~Joiner() {
      polling = false;
      for (auto& t : threads) {
        if (t.joinable()) t.join();
      }
    }
  } joiner{polling, pollers};
  ASSERT_TRUE(c.eventually([&] { return polls > 20; }));
  std::string body;
  EXPECT_EQ(c.post("/api/robots/r1/stop", "", &body), 200);
  const auto answer = json::parse(body, nullptr, false);
  EXPECT_EQ(answer["state"], "stopped") << body;
  EXPECT_EQ(answer["motors_stopped"], true) << body;
  polling = false;
  for (auto& t : pollers) t.join();
  // The streams saw the stop (the state in their samples).
  EXPECT_NE(streams.front()->read_until("\"state\":\"stopped\"").find("\"state\":\"stopped\""), std::string::npos);
}

TEST(ClassroomConfig, StreamLimitAndTlsKeys) {
  auto cfg = parse_classroom_config("[server]\nmax_streams = 8\ntls_cert_file = \"c.pem\"\ntls_key_file = \"k.pem\"\n"
                                    "[[robot]]\nname = \"a\"\n",
                                    "class.toml");
  ASSERT_TRUE(cfg) << cfg.error();
  EXPECT_EQ(cfg->server.max_streams, 8u);
  EXPECT_EQ(cfg->server.tls_cert_file, "c.pem");
  EXPECT_EQ(parse_error("[server]\nmax_streams = 0\n[[robot]]\nname = \"a\"\n").rfind("class.toml:2: max_streams must be in", 0), 0u);
  EXPECT_EQ(parse_error("[server]\nmax_streams = 2.5\n[[robot]]\nname = \"a\"\n"), "class.toml:2: max_streams must be a whole number");
  EXPECT_EQ(parse_error("[server]\ntls_cert_file = \"c.pem\"\n[[robot]]\nname = \"a\"\n"),
            "class.toml:2: TLS needs both tls_cert_file and tls_key_file");
  ServerSettings s;
  s.host = "0.0.0.0";
  s.token = "t";
  EXPECT_NE(plain_http_warning(s).find("without TLS"), std::string::npos);
  s.tls_cert_file = "c.pem";
  EXPECT_EQ(plain_http_warning(s), "");
  s = ServerSettings{};
  EXPECT_EQ(plain_http_warning(s), "");  // loopback
}

}  // namespace
}  // namespace nxtloop::daemon

namespace nxtloop::daemon {
namespace {

// Issue 16: a log_dir that cannot be written does not stop control; the API and /metrics
// say the CSV stopped, and it resumes when the folder can be made.
TEST(ClassroomRobot, AnUnwritableLogDirStopsTheCsvNotTheRobot) {
  const auto dir = std::filesystem::temp_directory_path() / ("nxtloop-logdir-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const auto blocker = dir / "runs";
  { std::ofstream{blocker} << "a file where the folder should be"; }
  auto cfg = parse_classroom_config("[[robot]]\nname = \"r\"\nexperiment = \"orientation\"\ntarget_deg = 90\nrate_hz = 50\n",
                                    "t.toml");
  ASSERT_TRUE(cfg) << cfg.error();
  ClassroomRobot robot{cfg->robots[0], blocker.string()};
  robot.start_thread();
  const auto eventually = [](auto p) {
    for (int i = 0; i < 2000 && !p(); ++i) std::this_thread::sleep_for(10ms);
    return p();
  };
  ASSERT_TRUE(eventually([&] { return robot.metrics().cycles > 20; }));
  auto s = robot.snapshot();
  EXPECT_EQ(s.state, RobotState::Running);
  EXPECT_FALSE(robot.metrics().csv_ok.load());
  EXPECT_NE(s.csv_error.find("Not a directory"), std::string::npos) << s.csv_error;
  EXPECT_EQ(s.last_error.rfind("telemetry stopped: ", 0), 0u) << s.last_error;
  EXPECT_GE(robot.metrics().csv_errors.load(), 1u);
  std::filesystem::remove(blocker);
  ASSERT_TRUE(eventually([&] { return robot.metrics().csv_ok.load(); }));
  EXPECT_EQ(robot.snapshot().csv_error, "");
  robot.shut_down();
  std::ifstream csv{robot.snapshot().csv};
  std::string header, first;
  ASSERT_TRUE(std::getline(csv, header));
  EXPECT_EQ(header.rfind("cycle,t_s,", 0), 0u);
  ASSERT_TRUE(std::getline(csv, first));
  EXPECT_EQ(first.rfind("0,", 0), 0u);  // the rows from before the folder came are there
  EXPECT_EQ(robot.metrics().csv_rows_lost.load(), 0u);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace nxtloop::daemon

namespace nxtloop::daemon {
namespace {

// Issue 16: generated bad input on every endpoint. Random methods, paths (real ones, real
// ones with random robots and segments, random bytes), bodies (random JSON of random types
// and sizes, the API's own keys with random values, broken JSON, past the size limit) and
// tokens (right, wrong, none), sent as raw bytes. Every answer is 200, 400, 401, 404, 405,
// 408, 413 or 431, every error has a JSON body with "error", and a robot's settings change
// only on a 200.
struct Generator {
  std::mt19937_64 rng;
  explicit Generator(std::uint64_t seed) : rng(seed) {}
  std::size_t below(std::size_t n) { return std::uniform_int_distribution<std::size_t>{0, n - 1}(rng); }
  bool coin(double p = 0.5) { return std::bernoulli_distribution{p}(rng); }
  std::string bytes(std::size_t n, bool printable) {
    std::string s;
    for (std::size_t i = 0; i < n; ++i) s += static_cast<char>(printable ? 33 + below(94) : below(256));
    return s;
  }
  json value(int depth) {
    switch (below(depth > 2 ? 5 : 7)) {
      case 0: return nullptr;
      case 1: return coin();
      case 2: {
        const double specials[] = {0.0, -1.0, 1e308, -1e308, 360.0, 360.0001, -0.0, 1e-320, 100.0, 1e6, 1e6 + 1};
        return coin() ? json(specials[below(std::size(specials))]) : json(std::uniform_real_distribution<>{-1e4, 1e4}(rng));
      }
      case 3: return static_cast<std::int64_t>(rng());
      case 4: return bytes(below(40), true);
      case 5: {
        json a = json::array();
        for (std::size_t i = below(6); i > 0; --i) a.push_back(value(depth + 1));
        return a;
      }
      default: {
        json o = json::object();
        for (std::size_t i = below(6); i > 0; --i) o[key()] = value(depth + 1);
        return o;
      }
    }
  }
  std::string key() {
    const char* keys[] = {"target_deg", "waypoints", "ge", "gr", "gu", "L", "x", ""};
    return coin(0.8) ? keys[below(std::size(keys))] : bytes(below(10), true);
  }
  std::string body() {
    switch (below(6)) {
      case 0: return "";
      case 1: return value(0).dump();
      case 2: {  // the API's own shapes with random values
        json o;
        for (const char* k : {"target_deg", "waypoints", "ge", "gr", "gu"}) {
          if (coin(0.4)) o[k] = coin(0.3) ? json::array({json::array({value(2), value(2)})}) : value(2);
        }
        return o.dump();
      }
      case 3: {  // JSON cut short or with a byte changed
        auto s = value(0).dump();
        if (!s.empty() && coin()) s[below(s.size())] = static_cast<char>(below(256));
        return s.substr(0, below(s.size() + 1));
      }
      case 4: return bytes(below(200), false);
      default: return std::string(below(2) ? 16 * 1024 + 1 + below(4000) : below(16 * 1024), coin() ? ' ' : '[');
    }
  }
  std::string path() {
    const char* robots[] = {"r1", "r2", "nobody", "%72%31", "", "r1/x", "..", "%00", "r1%2Fstop"};
    const char* verbs[] = {"start", "stop", "setpoint", "gains", "telemetry", "", "nope"};
    switch (below(6)) {
      case 0: return "/api/robots";
      case 1: return fmt::format("/api/robots/{}", robots[below(std::size(robots))]);
      case 2:
      case 4: return fmt::format("/api/robots/{}/{}", robots[below(std::size(robots))], verbs[below(std::size(verbs))]);
      case 3: {
        const char* others[] = {"/metrics", "/", "/static/../../etc/passwd", "/static/nothing.js", "/api", "//api/robots",
                                "/api/robots?x=1", "/api/robots/r1/setpoint?target_deg=1"};
        return others[below(std::size(others))];
      }
      default: return "/" + bytes(below(30), true);
    }
  }
  std::string method() {
    const char* m[] = {"GET", "POST", "PUT", "DELETE", "PATCH", "HEAD", "OPTIONS", "get", "BREW"};
    if (coin(0.7)) return coin(0.6) ? "POST" : "GET";
    return m[below(std::size(m))];
  }
};

json settings_of(ClassroomRobot& r) {
  const auto s = r.snapshot();
  json w = json::array();
  for (const auto& p : s.settings.config.waypoints) w.push_back({p.x(), p.y()});
  const auto& f = s.settings.config.orientation.fuzzy;
  return {{"experiment", s.experiment}, {"target", s.settings.config.target_deg}, {"waypoints", w},
          {"gains", {f.Ge, f.Gr, f.Gu}}};
}

TEST(ClassroomApi, GeneratedBadInputGetsAJsonErrorAndChangesNothing) {
  Classroom c{"", "s3cret"};
  Generator g{20261217};
  std::map<int, int> statuses;
  const std::set<int> allowed{200, 400, 401, 404, 405, 408, 413, 431};
  for (int i = 0; i < 1500; ++i) {
    const auto method = g.method(), path = g.path(), body = g.body();
    std::string request = method + " " + path + " HTTP/1.1\r\nHost: x\r\nConnection: close\r\n";
    const auto token = g.coin(0.7) ? 1 : g.below(4);
    if (token == 1) request += "Authorization: Bearer s3cret\r\n";
    if (token == 2) request += "Authorization: Bearer " + g.bytes(g.below(12), true) + "\r\n";
    if (token == 3) request += "Authorization: s3cret\r\n";
    if (!body.empty() || g.coin(0.2)) request += fmt::format("Content-Length: {}\r\n", body.size());
    request += "\r\n" + body;
    const auto before = json{settings_of(*c.robots[0]), settings_of(*c.robots[1])};
    if (std::getenv("NXTLOOP_TRACE_CASES")) std::fprintf(stderr, "case %d: %s %s %zu %zu\n", i, method.c_str(), path.c_str(), body.size(), token);
    testing::RawClient client{c.port};
    ASSERT_TRUE(client.connected);
    ::send(client.fd, request.data(), request.size(), MSG_NOSIGNAL);
    client.read_until("\r\n\r\n");
    // A stream (the right token on a robot's telemetry) stays open: its head is the answer.
    if (client.got.find("text/event-stream") == std::string::npos) client.wait_closed();
    const auto& got = client.got;
    const std::string what = fmt::format("case {}: {} {} ({} body bytes, token {})", i, method, path, body.size(), token);
    ASSERT_EQ(got.rfind("HTTP/1.1 ", 0), 0u) << what << "\n" << got.substr(0, 200);
    const int status = std::stoi(got.substr(9, 3));
    ++statuses[status];
    EXPECT_TRUE(allowed.contains(status)) << what << "\n" << got.substr(0, 300);
    const auto end = got.find("\r\n\r\n");
    if (status != 200 && method != "HEAD") {
      const auto j = json::parse(got.substr(end + 4), nullptr, false);
      EXPECT_TRUE(j.is_object() && j.contains("error") && j["error"].is_string()) << what << "\n" << got.substr(0, 300);
    }
    const auto after = json{settings_of(*c.robots[0]), settings_of(*c.robots[1])};
    if (status != 200) {
      EXPECT_EQ(before, after) << what;
    }
    if (HasFailure()) break;
  }
  std::string summary;
  for (auto [s, n] : statuses) summary += fmt::format(" {}: {}", s, n);
  std::printf("answers by status:%s\n", summary.c_str());
  EXPECT_GT(statuses[200], 20);
  EXPECT_GT(statuses[400], 20);
  EXPECT_GT(statuses[401], 20);
  EXPECT_GT(statuses[404], 20);
}

}  // namespace
}  // namespace nxtloop::daemon
