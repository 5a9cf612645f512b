// SPDX-License-Identifier: GPL-3.0-or-later
// The dashboard in a real headless browser (Debian's chromium): every robot appears and its
// plots update.
#include <gtest/gtest.h>
#include <httplib.h>

#include <nlohmann/json.hpp>
#include <thread>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <regex>

#include "tests/support/child_process.hpp"

namespace nxtloop::daemon {
namespace {

using namespace std::chrono_literals;
using testing::ChildProcess;

TEST(DashboardChromium, EveryRobotAppearsAndItsPlotsUpdate) {
  const char* chromium = "/usr/bin/chromium";
  if (::access(chromium, X_OK) != 0) GTEST_SKIP() << "chromium is not installed (scripts/setup installs it)";
  const auto dir = std::filesystem::temp_directory_path() / ("nxtloop-dashboard-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto config = dir / "classroom.toml";
  std::ofstream{config} << "[server]\nlisten = \"127.0.0.1:0\"\nlog_dir = \"" << (dir / "runs").string() << "\"\n"
                        << "[[robot]]\nname = \"alpha\"\nexperiment = \"orientation\"\ntarget_deg = 90\n"
                        << "[[robot]]\nname = \"beta\"\nexperiment = \"path\"\nwaypoints = [[3, 3]]\n";
  ChildProcess daemon{{NXTLOOPD_BIN, "--config", config.string(), "--log-level", "warn"}};
  auto ready = daemon.read_line(10s);
  ASSERT_TRUE(ready.has_value());
  ASSERT_EQ(ready->rfind("ready http://127.0.0.1:", 0), 0u) << *ready;
  const std::string url = ready->substr(6, ready->find(' ', 6) - 6);
  // Chromium's virtual time runs ahead of the real one: the page is opened once both robots
  // have sent telemetry (their link probe done), so that its 4 virtual seconds see rows come.
  {
    httplib::Client api{"127.0.0.1", std::stoi(url.substr(url.rfind(':') + 1))};
    bool flowing = false;
    for (int i = 0; i < 500 && !flowing; ++i) {
      if (auto res = api.Get("/api/robots"); res && res->status == 200) {
        const auto all = nlohmann::json::parse(res->body, nullptr, false);
        flowing = all.is_array() && all.size() == 2 && all[0]["telemetry"].is_object() && all[1]["telemetry"].is_object();
      }
      if (!flowing) std::this_thread::sleep_for(20ms);
    }
    ASSERT_TRUE(flowing) << "the robots sent no telemetry";
  }
  ChildProcess browser{{chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                        "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic",
                        "--user-data-dir=" + (dir / "profile").string(), "--virtual-time-budget=4000", "--dump-dom", url}};
  std::string dom;
  while (auto line = browser.read_line(60s)) dom += *line + "\n";
  EXPECT_EQ(browser.wait(30s), 0);
  const std::regex panel{R"re(<section class="robot" data-name="(\w+)" data-points="(\d+)" data-state="(\w+)")re"};
  std::map<std::string, int> points;
  for (auto it = std::sregex_iterator(dom.begin(), dom.end(), panel); it != std::sregex_iterator(); ++it) {
    points[(*it)[1]] = std::stoi((*it)[2]);
    EXPECT_EQ((*it)[3], "running");
  }
  ASSERT_EQ(points.size(), 2u) << dom.substr(0, 2000);
  EXPECT_GE(points["alpha"], 3);  // the plots received telemetry more than once
  EXPECT_GE(points["beta"], 3);
  EXPECT_NE(dom.find("uplot"), std::string::npos);  // drawn by uPlot
  daemon.terminate();
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace nxtloop::daemon
