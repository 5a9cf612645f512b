// SPDX-License-Identifier: GPL-3.0-or-later
// nxtloopd killed outright (SIGKILL, as a power cut or the OOM killer would): every robot's
// CSV holds whole rows only, and the rows up to about a second before the kill (issue 16).
// The loss in seconds is printed, not asserted (it is a wall-clock figure on a shared host);
// bench/kill_durability.py measures it over many kills.
#include <signal.h>
#include <unistd.h>

#include <gtest/gtest.h>
#include <httplib.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "tests/support/child_process.hpp"

namespace nxtloop::daemon {
namespace {

using namespace std::chrono_literals;
using testing::ChildProcess;

TEST(NxtloopdKill, SigkillLeavesWholeRowsInEveryCsv) {
  const auto dir = std::filesystem::temp_directory_path() / ("nxtloop-kill-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir / "runs");
  const auto config = dir / "class.toml";
  {
    std::ofstream f{config};
    f << "[server]\nlisten = \"127.0.0.1:0\"\nlog_dir = \"" << (dir / "runs").string() << "\"\n";
    for (int i = 0; i < 3; ++i) {
      f << "[[robot]]\nname = \"k" << i << "\"\nexperiment = \"orientation\"\ntarget_deg = 270\nrate_hz = 50\n";
    }
  }
  std::vector<double> t0(3, 0.0);
  std::chrono::steady_clock::time_point polled_at, killed_at;
  {
    ChildProcess daemon{{NXTLOOPD_BIN, "--config", config.string(), "--log-level", "warn"}};
    auto ready = daemon.read_line(20s);
    ASSERT_TRUE(ready.has_value());
    const auto port = std::stoi(ready->substr(ready->rfind(':') + 1));
    httplib::Client client{"127.0.0.1", port};
    bool running = false;
    for (int i = 0; i < 500 && !running; ++i) {
      std::this_thread::sleep_for(20ms);
      auto res = client.Get("/api/robots");
      if (!res) continue;
      const auto all = nlohmann::json::parse(res->body);
      running = true;
      for (std::size_t r = 0; r < 3; ++r) {
        const auto& t = all[r]["telemetry"];
        running = running && t.is_object() && t["t_s"].get<double>() > 1.0;
        if (t.is_object()) t0[r] = t["t_s"].get<double>();
      }
      polled_at = std::chrono::steady_clock::now();
    }
    ASSERT_TRUE(running);
    // Unpolled for over two seconds: the robots' rows are back to their slowest (a second).
    std::this_thread::sleep_for(3s);
    killed_at = std::chrono::steady_clock::now();
    ASSERT_EQ(::kill(daemon.pid(), SIGKILL), 0);
    EXPECT_NE(daemon.wait(10s), 0);
  }
  const double elapsed = std::chrono::duration<double>(killed_at - polled_at).count();
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator{dir / "runs"}) {
    std::ifstream f{e.path(), std::ios::binary};
    std::stringstream s;
    s << f.rdbuf();
    const auto text = s.str();
    ASSERT_FALSE(text.empty()) << e.path();
    EXPECT_EQ(text.back(), '\n') << e.path() << ": a torn last row";
    std::istringstream lines{text};
    std::string line, last;
    int rows = -1;
    while (std::getline(lines, line)) {
      EXPECT_EQ(std::count(line.begin(), line.end(), ','), 28) << e.path() << ": " << line;
      last = line, ++rows;
    }
    EXPECT_GT(rows, 50) << e.path();
    const auto robot = e.path().filename().string().substr(1, 1);
    const double last_t = std::stod(last.substr(last.find(',') + 1));
    // The robot was at least at t0 when polled (its latest row then is at most 0.2 s old:
    // it had just been polled), and ran on until the kill.
    const double lost_at_most = t0[static_cast<std::size_t>(std::stoi(robot))] + 0.2 + elapsed - last_t;
    std::printf("%s: %d rows, the last at t=%.3f s; lost at most %.2f s of rows\n", e.path().filename().c_str(), rows,
                last_t, lost_at_most);
    ++files;
  }
  EXPECT_EQ(files, 3);
  std::filesystem::remove_all(dir);
}


// Issue 24: SIGTERM stops every robot and ends the daemon whatever it is doing; a SIGUSR2
// from outside (nxtloopd's signal thread uses one of its own at exit) changes nothing.
TEST(NxtloopdSignals, AStraySigusr2IsIgnoredAndSigtermStillEndsTheDaemon) {
  const auto dir = std::filesystem::temp_directory_path() / ("nxtloop-signals-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir / "runs");
  const auto config = dir / "class.toml";
  std::ofstream{config} << "[server]\nlisten = \"127.0.0.1:0\"\nlog_dir = \"" << (dir / "runs").string()
                        << "\"\n[[robot]]\nname = \"s1\"\nexperiment = \"orientation\"\ntarget_deg = 270\n";
  ChildProcess daemon{{NXTLOOPD_BIN, "--config", config.string(), "--log-level", "warn"}};
  auto ready = daemon.read_line(20s);
  ASSERT_TRUE(ready.has_value());
  const auto port = std::stoi(ready->substr(ready->rfind(':') + 1));
  ASSERT_EQ(::kill(daemon.pid(), SIGUSR2), 0);
  httplib::Client client{"127.0.0.1", port};
  bool answering = false;
  for (int i = 0; i < 100 && !answering; ++i) {
    std::this_thread::sleep_for(20ms);
    auto res = client.Get("/api/robots");
    answering = res && res->status == 200;
  }
  EXPECT_TRUE(answering) << "SIGUSR2 ended the daemon";
  ASSERT_EQ(::kill(daemon.pid(), SIGTERM), 0);
  EXPECT_EQ(daemon.wait(30s), 0) << "SIGTERM did not end the daemon cleanly";
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace nxtloop::daemon
