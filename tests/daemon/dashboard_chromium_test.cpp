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

#include "tests/support/child_process.hpp"
#include "tests/support/headless_chromium.hpp"

namespace nxtloop::daemon {
namespace {

using namespace std::chrono_literals;
using testing::ChildProcess;
using testing::HeadlessChromium;

TEST(DashboardChromium, EveryRobotAppearsAndItsPlotsUpdate) {
  if (!HeadlessChromium::installed()) GTEST_SKIP() << "chromium is not installed (scripts/setup installs it)";
  const auto dir = std::filesystem::temp_directory_path() / ("nxtloop-dashboard-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto config = dir / "classroom.toml";
  std::ofstream{config} << "[server]\nlisten = \"127.0.0.1:0\"\nlog_dir = \"" << (dir / "runs").string() << "\"\n"
                        << "[[robot]]\nname = \"alpha\"\nexperiment = \"orientation\"\ntarget_deg = 90\n"
                        << "controller = \"" NXTLOOP_EXAMPLES_DIR "/controllers/pd9.fll\"\n"
                        << "[[robot]]\nname = \"beta\"\nexperiment = \"path\"\nwaypoints = [[3, 3]]\n";
  ChildProcess daemon{{NXTLOOPD_BIN, "--config", config.string(), "--log-level", "warn"}};
  auto ready = daemon.read_line(10s);
  ASSERT_TRUE(ready.has_value());
  ASSERT_EQ(ready->rfind("ready http://127.0.0.1:", 0), 0u) << *ready;
  const std::string url = ready->substr(6, ready->find(' ', 6) - 6);
  // The page is opened once both robots send telemetry (their link probe done).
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
  // The page is read while it runs, on the real clock, until each robot's plots have
  // received telemetry more than once (or 30 s pass).
  HeadlessChromium browser{(dir / "profile").string()};
  ASSERT_TRUE(browser.started()) << browser.error();
  const auto tab = browser.open(url, 30s);
  ASSERT_TRUE(tab.has_value()) << browser.error();
  const std::string panels =
      "[...document.querySelectorAll('section.robot')].map(s => ({name: s.dataset.name, points: Number(s.dataset.points),"
      " state: s.dataset.state, uplot: s.querySelector('.uplot') !== null}))";
  const auto shown = browser.wait_for(
      *tab, panels,
      [](const nlohmann::json& v) {
        if (!v.is_array() || v.size() != 2) return false;
        for (const auto& p : v)
          if (p["points"].get<int>() < 3) return false;
        return true;
      },
      30s);
  ASSERT_TRUE(shown.is_array()) << browser.error();
  std::map<std::string, int> points;
  for (const auto& p : shown) {
    points[p["name"].get<std::string>()] = p["points"].get<int>();
    EXPECT_EQ(p["state"], "running") << p.dump();
    EXPECT_TRUE(p["uplot"].get<bool>()) << p.dump();  // drawn by uPlot
  }
  ASSERT_EQ(points.size(), 2u) << shown.dump();
  EXPECT_GE(points["alpha"], 3) << shown.dump();  // the plots received telemetry more than once
  EXPECT_GE(points["beta"], 3) << shown.dump();
  // Each robot's controller is shown; its surface button draws the control surface.
  const auto controllers = browser.evaluate(
      *tab, "[...document.querySelectorAll('section.robot')].map(s => s.dataset.controller + ' ' + s.dataset.controllerKind)",
      10s);
  ASSERT_TRUE(controllers.has_value()) << browser.error();
  EXPECT_EQ(*controllers, nlohmann::json::parse(R"(["pd9.fll fll", "fuzzy-pd fuzzy-pd"])"));
  ASSERT_TRUE(browser.evaluate(*tab, "document.querySelector('section[data-name=alpha] .controller button').click(), true", 10s));
  const auto drawn = browser.wait_for(
      *tab, "(() => { const i = document.querySelector('section[data-name=alpha] img.surface');"
            " return !i.hidden && i.complete && i.naturalWidth > 0 ? i.naturalWidth : 0; })()",
      [](const nlohmann::json& v) { return v.is_number() && v.get<int>() > 0; }, 60s);
  EXPECT_GT(drawn.is_number() ? drawn.get<int>() : 0, 300) << "the surface image did not load";
  EXPECT_EQ(browser.close(), 0);
  daemon.terminate();
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace nxtloop::daemon
