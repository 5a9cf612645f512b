// SPDX-License-Identifier: GPL-3.0-or-later
// The programs' options, run as the user runs them: every bad option or value of every
// nxtloop subcommand and of nxtloopd exits with status 2 and one line on standard error
// naming the option; numbers that are not finite are refused wherever a number is read;
// --rate and --law reach the run; --plot alone keeps the CSV next to the plot.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "sim/robot_config.hpp"
#include "tests/support/child_process.hpp"

namespace nxtloop::daemon {
namespace {

using namespace std::chrono_literals;

struct Exit {
  int status = -1;
  std::vector<std::string> lines;  // of the stream asked for
};

// Runs argv[0] with argv; collects its standard error (or standard output) line by line.
Exit run_program(std::vector<std::string> argv, bool want_stdout = false) {
  std::vector<std::string> sh{"/bin/sh", "-c",
                              want_stdout ? "exec \"$0\" \"$@\" 2>/dev/null </dev/null"
                                          : "exec \"$0\" \"$@\" 2>&1 >/dev/null </dev/null"};
  sh.insert(sh.end(), argv.begin(), argv.end());
  testing::ChildProcess child{sh};
  Exit e;
  if (!child.started()) return e;
  while (auto line = child.read_line(60s))
    e.lines.push_back(*line);
  e.status = child.wait(60s);
  return e;
}

std::string joined(const std::vector<std::string>& lines) {
  std::string s;
  for (const auto& l : lines)
    s += l + "\n";
  return s;
}

std::vector<std::string> split(const std::string& words) {
  std::vector<std::string> out;
  std::istringstream in{words};
  for (std::string w; in >> w;)
    out.push_back(w);
  return out;
}

// One bad command line, and what its one line must say.
struct Bad {
  std::string args;   // split on spaces
  std::string names;  // the option, or the words, the line must hold
};

void expect_refused(const std::string& program, const std::string& prefix,
                    const std::vector<Bad>& cases) {
  for (const auto& c : cases) {
    auto argv = split(c.args);
    argv.insert(argv.begin(), program);
    const auto e = run_program(argv);
    EXPECT_EQ(e.status, 2) << c.args << "\n" << joined(e.lines);
    ASSERT_EQ(e.lines.size(), 1u) << c.args << "\n" << joined(e.lines);
    EXPECT_EQ(e.lines[0].rfind(prefix, 0), 0u) << c.args << ": " << e.lines[0];
    EXPECT_NE(e.lines[0].find(c.names), std::string::npos) << c.args << ": " << e.lines[0];
  }
}

std::string temp_dir(const std::string& stem) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("nxtloop-cli-" + stem + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

std::size_t count_lines(const std::string& path) {
  std::ifstream f{path};
  std::size_t n = 0;
  for (std::string line; std::getline(f, line);)
    ++n;
  return n;
}

const std::string kOrient = "run orientation --target 90 --no-progress ";
const std::string kPath = "run path --no-progress ";

TEST(NxtloopOptions, BadRunOptionsExitTwoWithOneLineNamingTheOption) {
  expect_refused(NXTLOOP_BIN, "nxtloop run",
                 {
                     {kOrient + "--iterations -5", "--iterations"},
                     {kOrient + "--iterations 0", "--iterations"},
                     {kOrient + "--iterations 2.5", "--iterations"},
                     {kOrient + "--iterations 1e3", "--iterations"},
                     {kOrient + "--iterations 99999999999", "--iterations"},
                     {kOrient + "--iterations", "--iterations"},
                     {kOrient + "--iterations 5 --iterations 6", "--iterations"},
                     {"run orientation --target 1e309", "--target"},
                     {"run orientation --target inf", "--target"},
                     {"run orientation --target -inf", "--target"},
                     {"run orientation --target nan", "--target"},
                     {"run orientation --target 400", "--target"},
                     {"run orientation --target north", "--target"},
                     {"run orientation", "--target"},
                     {kOrient + "--duration 0", "--duration"},
                     {kOrient + "--duration -1", "--duration"},
                     {kOrient + "--duration nan", "--duration"},
                     {kOrient + "--duration 1e309", "--duration"},
                     {kOrient + "--duration 100000", "--duration"},
                     {kOrient + "--rate 1000 --duration 86400", "--duration"},
                     {kOrient + "--rate 0", "--rate"},
                     {kOrient + "--rate -5", "--rate"},
                     {kOrient + "--rate inf", "--rate"},
                     {kOrient + "--rate nan", "--rate"},
                     {kOrient + "--rate 2000", "--rate"},
                     {kOrient + "--rate fast", "--rate"},
                     {kOrient + "--law pid", "--law"},
                     {kOrient + "--timeout 0", "--timeout"},
                     {kOrient + "--timeout -1", "--timeout"},
                     {kOrient + "--timeout inf", "--timeout"},
                     {kOrient + "--timeout 100000", "--timeout"},
                     {kOrient + "--gains 1,2", "--gains"},
                     {kOrient + "--gains 1,nan,2", "--gains"},
                     {kOrient + "--gains 1,2,1e309", "--gains"},
                     {kOrient + "--gains 1,2,3,4", "--gains"},
                     // The ranges (control/gain_limits.hpp), in the law's units: compensated by default.
                     {kOrient + "--gains 20,50,0.3", "--gains: Gr = 50 is outside its range"},
                     {kOrient + "--gains 0,0.3,0.3", "--gains: Ge = 0 is outside its range"},
                     {kOrient + "--gains 20,0.3,1e308", "--gains: Gu = 1e+308 is outside its range"},
                     {kOrient + "--gains 20,0.3,5e-324", "--gains: Gu = 5e-324 is outside its range"},
                     {kOrient + "--gains 20,2000,0.5 --law paper", "(per degree a sample, the paper's law)"},
                     {kPath + "--gains 4.7,-0.025,1.01", "--gains: Gr = -0.025 is outside its range"},
                     {kOrient + "--controller pid --pid 1e308,1e308,1e308", "--pid: KP = 1e+308 is outside its range"},
                     {kOrient + "--controller pid --pid 1e6,0,5e-324", "--pid: KP = 1000000 is outside its range"},
                     {kOrient + "--controller pid --pid 1,0,5e-324", "--pid: KD = 5e-324 is outside its range"},
                     {kOrient + "--L 0", "--L"},
                     {kOrient + "--L -360", "--L"},
                     {kOrient + "--L inf", "--L"},
                     {kOrient + "--emu-heading nan", "--emu-heading"},
                     {kOrient + "--emu-heading 400", "--emu-heading"},
                     {kOrient + "--emu-latency inf", "--emu-latency"},
                     {kOrient + "--emu-latency 5:nan", "--emu-latency"},
                     {kOrient + "--seed -1", "--seed"},
                     {kOrient + "--seed x", "--seed"},
                     {kOrient + "--brick nowhere", "--brick"},
                     {kOrient + "--clock fast", "--clock"},
                     {kOrient + "--log-level loud", "--log-level"},
                     {kOrient + "--frobnicate", "--frobnicate"},
                     {kOrient + "--csv /tmp/same.x --plot /tmp/same.x", "--plot"},
                     {kPath + "--waypoints 1,inf", "--waypoints"},
                     {kPath + "--waypoints 1,1;nan,0", "--waypoints"},
                     {kPath + "--waypoints 1e309,0", "--waypoints"},
                     {kPath + "--tolerance 0", "--tolerance"},
                     {kPath + "--tolerance nan", "--tolerance"},
                     {kPath + "--kp inf", "--kp"},
                     {kPath + "--kp 0", "--kp"},
                     {kPath + "--v-max -1", "--v-max"},
                     {kPath + "--heading-source north", "--heading-source"},
                     {kPath + "--iterations 0", "--iterations"},
                     {kPath + "--duration inf", "--duration"},
                     {kPath + "--rate 0", "--rate"},
                     {"run", "expected a subcommand, orientation or path"},
                     {"run sideways", "expected a subcommand, orientation or path, not 'sideways'"},
                 });
}

TEST(NxtloopOptions, BadOptionsOfEveryOtherSubcommandExitTwoWithOneLine) {
  const std::string c = " --L 360 --ge 20 --gr 2 --gu 0.5";
  expect_refused(
      NXTLOOP_BIN, "nxtloop",
      {
          {"", "subcommand"},
          {"dance", "expected a subcommand, info, fuzzy, surface, export, run, compare, adapters or helper, not 'dance'"},
          {"--log-level loud info", "--log-level"},
          {"info --timeout 0", "--timeout"},
          {"info --timeout nan", "--timeout"},
          {"info --timeout 1e309", "--timeout"},
          {"info --brick nowhere", "--brick"},
          {"fuzzy --L 0 --ge 1 --gr 1 --gu 1", "--L"},
          {"fuzzy --L inf --ge 1 --gr 1 --gu 1", "--L"},
          {"fuzzy --L 360 --ge nan --gr 1 --gu 1", "--ge"},
          {"fuzzy --L 360 --ge 1 --gr 1e309 --gu 1", "--gr"},
          {"fuzzy --L 360 --ge 1 --gr 1 --gu -inf", "--gu"},
          {"fuzzy" + c + " --H -1", "--H"},
          {"fuzzy" + c + " --method fuzzy", "--method"},
          {"fuzzy --experiment dance", "--experiment"},
          {"export --law pid --format fll", "--law"},
          {"surface --controller nothing --out /tmp/nxtloop-never.csv", "--controller"},
          {"run orientation --target 90 --controller pd", "--controller"},
          {"run orientation --target 90 --pid 1,2,3", "--pid"},
          {"run orientation --target 90 --controller pid --pid 1,2", "--pid"},
          {"compare orientation --target 90", "--controllers"},
          {"compare orientation --target 90 --controllers fuzzy-pd", "--controllers"},
          {"compare path --controllers fuzzy-pd,pid --pid 1,nan,2", "--pid"},
          {"compare path --controllers fuzzy-pd,pid --pid 1e6,0,0", "--pid: KP = 1000000 is outside its range"},
          {"compare orientation --target 90 --controllers fuzzy-pd,pid --gains 20,50,0.3", "--gains: Gr = 50"},
          {"surface" + c + " --out /tmp/nxtloop-never.csv --points 1", "--points"},
          {"surface" + c + " --out /tmp/nxtloop-never.csv --points -5", "--points"},
          {"surface" + c + " --out /tmp/nxtloop-never.csv --points nan", "--points"},
          {"surface" + c + " --out /tmp/nxtloop-never.csv --points 5000", "--points"},
          {"surface" + c, "--out"},
          {"export" + c + " --format xml", "--format"},
          {"export --L nan --ge 1 --gr 1 --gu 1 --format fll", "--L"},
      });
}

TEST(NxtloopdOptions, BadOptionsAndFilesExitTwoWithOneLine) {
  expect_refused(NXTLOOPD_BIN, "nxtloopd",
                 {
                     {"", "--config"},
                     {"--config", "--config"},
                     {"--config x.toml --bogus", "--bogus"},
                     {"--config x.toml --log-level loud", "--log-level"},
                 });
  const auto dir = temp_dir("d");
  const auto file = dir + "/class.toml";
  for (const std::string value : {"inf", "-inf", "nan", "\"fast\"", "0", "250", "true"}) {
    std::ofstream{file} << "[[robot]]\nname = \"a\"\nrate_hz = " << value << "\n";
    expect_refused(NXTLOOPD_BIN, file + ":3: rate_hz", {{"--config " + file, "rate_hz"}});
  }
  std::ofstream{file} << "[[robot]]\nname = \"a\"\ntarget_deg = nan\n";
  expect_refused(NXTLOOPD_BIN, file + ":3: target_deg must be a finite number",
                 {{"--config " + file, "nan"}});
  std::ofstream{file} << "[[robot]]\nname = \"a\"\nlaw = \"pid\"\n";
  expect_refused(NXTLOOPD_BIN, file + ":3: law", {{"--config " + file, "compensated"}});
  std::filesystem::remove_all(dir);
}

TEST(NxtloopOptions, RateAndLawReachTheRun) {
  const auto dir = temp_dir("rate");
  const auto csv = dir + "/r.csv";
  auto e = run_program(split(std::string{NXTLOOP_BIN} + " " + kOrient +
                             "--iterations 20 --rate 50 --law paper --csv " + csv),
                       true);
  ASSERT_EQ(e.status, 0) << joined(e.lines);
  EXPECT_NE(joined(e.lines).find("cycles           20 at 50 Hz"), std::string::npos)
      << joined(e.lines);
  EXPECT_EQ(count_lines(csv), 21u);
  e = run_program(split(std::string{NXTLOOP_BIN} + " " +
                        "run orientation --target -90 --no-progress --iterations 20 --rate auto"),
                  true);
  ASSERT_EQ(e.status, 0) << joined(e.lines);
  // The default is auto too; 25.5 Hz is a number, not only a whole one.
  e = run_program(split(std::string{NXTLOOP_BIN} + " " + kPath +
                        "--waypoints 0.2,0 --rate 25.5 --law compensated"),
                  true);
  ASSERT_EQ(e.status, 0) << joined(e.lines);
  EXPECT_NE(joined(e.lines).find(" at 25.5 Hz"), std::string::npos) << joined(e.lines);
  std::filesystem::remove_all(dir);
}

// --gains is checked against the range of the law it is for: a rate gain of 50 is one the
// paper's law (per sample) takes and the compensated law (per second) refuses, wherever
// --law stands on the line.
TEST(NxtloopOptions, GainsAreCheckedInTheirLawsUnits) {
  auto e = run_program(split(std::string{NXTLOOP_BIN} + " " + kOrient + "--iterations 5 --gains 20,50,0.5 --law paper"), true);
  EXPECT_EQ(e.status, 0) << joined(e.lines);
  e = run_program(split(std::string{NXTLOOP_BIN} + " " + kOrient + "--iterations 5 --law paper --gains 20,50,0.5"), true);
  EXPECT_EQ(e.status, 0) << joined(e.lines);
  e = run_program(split(std::string{NXTLOOP_BIN} + " " + kOrient + "--iterations 5 --gains 20,50,0.5 --law compensated"));
  EXPECT_EQ(e.status, 2) << joined(e.lines);
  ASSERT_EQ(e.lines.size(), 1u) << joined(e.lines);
  EXPECT_EQ(e.lines[0], "nxtloop run orientation: --gains: Gr = 50 is outside its range: expected 0, or 1e-06 to 10 (per "
                        "degree a second, the compensated law)");
  // Every experiment's defaults, given as --gains, are inside.
  for (const std::string gains : {"--law paper --gains 20,2,0.5", "--gains 20,0.3,0.3"}) {
    e = run_program(split(std::string{NXTLOOP_BIN} + " " + kOrient + "--iterations 5 " + gains), true);
    EXPECT_EQ(e.status, 0) << gains << "\n" << joined(e.lines);
  }
  for (const std::string gains : {"--law paper --gains 4.7,0.025,1.01", "--gains 4.7,0.00025,1.01"}) {
    e = run_program(split(std::string{NXTLOOP_BIN} + " " + kPath + "--iterations 5 " + gains), true);
    EXPECT_EQ(e.status, 0) << gains << "\n" << joined(e.lines);
  }
}

// --plot without --csv: the plot is drawn, and its data kept beside it (o.png, o.csv).
TEST(NxtloopOptions, PlotWithoutCsvKeepsTheCsvNextToThePlot) {
  const auto dir = temp_dir("plot");
  const auto e = run_program(
      split(std::string{NXTLOOP_BIN} + " " + kOrient + "--plot " + dir + "/o.png"), true);
  ASSERT_EQ(e.status, 0) << joined(e.lines);
  const auto out = joined(e.lines);
  EXPECT_NE(out.find("csv              " + dir + "/o.csv"), std::string::npos) << out;
  EXPECT_NE(out.find("plot             " + dir + "/o.png"), std::string::npos) << out;
  EXPECT_EQ(count_lines(dir + "/o.csv"), 301u);  // the header and 300 cycles
  std::ifstream png{dir + "/o.png", std::ios::binary};
  char magic[8] = {};
  png.read(magic, sizeof magic);
  EXPECT_EQ(std::string(magic, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  // A plot named .csv does not overwrite itself: its data goes to o.csv.csv.
  const auto again = run_program(
      split(std::string{NXTLOOP_BIN} + " " + kOrient + "--iterations 30 --plot " + dir + "/p.csv"),
      true);
  EXPECT_EQ(again.status, 0) << joined(again.lines);
  EXPECT_EQ(count_lines(dir + "/p.csv.csv"), 31u);
  std::filesystem::remove_all(dir);
}

// The robot file (sim/robot_config.cpp): TOML's inf and nan are refused with FILE:LINE.
TEST(RobotFile, InfinitiesAndNanAreRefusedWithFileAndLine) {
  const auto dir = temp_dir("robot");
  const auto file = dir + "/robot.toml";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"battery_mv = nan\n", ":1: battery_mv must be a finite number"},
      {"name = \"r\"\nwheel_radius_m = inf\n", ":2: wheel_radius_m must be a finite number"},
      {"[motor]\nbacklash_deg = -nan\n", ":2: backlash_deg must be a finite number"},
      {"[compass]\n\nnoise_deg = +inf\n", ":3: noise_deg must be a finite number"},
  };
  for (const auto& [text, message] : cases) {
    std::ofstream{file} << text;
    auto r = sim::load_robot_config(file);
    ASSERT_FALSE(r.ok()) << text;
    EXPECT_EQ(r.error().rfind(file + message, 0), 0u) << r.error();
  }
  // And through nxtloop run --robot: status 2, one line.
  std::ofstream{file} << "battery_mv = nan\n";
  expect_refused(NXTLOOP_BIN, "nxtloop run",
                 {{kOrient + "--robot " + file, file + ":1: battery_mv"}});
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace nxtloop::daemon
