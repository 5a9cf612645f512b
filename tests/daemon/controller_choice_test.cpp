// SPDX-License-Identifier: GPL-3.0-or-later
// --controller: the built-in fuzzy PD exported (nxtloop export) and loaded back gives the same
// command every cycle, for both experiments and both laws; the examples are what nxtloop
// export writes; the hand-written nine-rule example runs both experiments at 100 Hz; bad
// files exit 2 with one line naming the file and the line.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "control/fuzzy_pd_export.hpp"
#include "daemon/cli/compare_command.hpp"
#include "daemon/loop/controller_choice.hpp"
#include "daemon/loop/experiment.hpp"
#include "sim/memory_link.hpp"
#include "sim/sim_clock.hpp"
#include "tests/support/child_process.hpp"

namespace nxtloop::daemon {
namespace {

using namespace std::chrono_literals;

const std::string kExamples = NXTLOOP_EXAMPLES_DIR "/controllers/";

struct Cycle {
  double u_ctl = 0, u = 0, power_a = 0, power_b = 0, error_deg = 0;
};

// Every cycle of one run on the in-process emulated brick (simulated clock, 100 Hz);
// `finished`, if given, says whether the experiment ended by itself (a path's last waypoint).
std::vector<Cycle> run(ExperimentConfig cfg, int cycles, bool* finished = nullptr) {
  sim::SimClock clock;
  sim::InProcessBrick emu{sim::InProcessBrickOptions{}, clock};
  protocol::BrickClient client{emu.link()};
  cfg.rate_auto = false;
  cfg.rate_hz = 100;
  Experiment e{client, clock, cfg};
  EXPECT_TRUE(e.set_up().ok());
  std::vector<Cycle> out;
  TelemetryRow row;
  for (int k = 0; k < cycles && !e.finished(); ++k) {
    clock.sleep_until(clock.now() + 10ms);
    if (!e.cycle(static_cast<std::uint64_t>(k), row)) break;
    out.push_back({row.u_ctl, row.u, row.power_a, row.power_b, row.error_deg});
  }
  if (finished) *finished = e.finished();
  return out;
}

std::string temp_file(const std::string& name, const std::string& text) {
  const auto path = std::filesystem::temp_directory_path() / (std::to_string(::getpid()) + "-" + name);
  std::ofstream{path} << text;
  return path.string();
}

ExperimentConfig config(ExperimentKind kind, ControlLaw law) {
  ExperimentConfig cfg;
  cfg.kind = kind;
  cfg.law = law;
  cfg.waypoints = {{1, 1}, {0, 1.5}};
  return cfg;
}

TEST(ControllerChoice, TheExportedFuzzyPdGivesTheSameCommandEveryCycle) {
  for (const auto kind : {ExperimentKind::Orientation, ExperimentKind::Path}) {
    for (const auto law : {ControlLaw::Compensated, ControlLaw::Paper}) {
      auto cfg = config(kind, law);
      const auto params = law_fuzzy_params(cfg, kind);
      const auto built_in = run(cfg, 600);
      ASSERT_GT(built_in.size(), 100u);
      for (const bool fis : {false, true}) {
        SCOPED_TRACE(::testing::Message() << (kind == ExperimentKind::Path ? "path" : "orientation") << ", "
                                          << (law == ControlLaw::Paper ? "paper" : "compensated") << ", "
                                          << (fis ? "fis" : "fll"));
        const auto file = temp_file(fis ? "exported.fis" : "exported.fll",
                                    fis ? control::to_fis(params) : control::to_fll(params));
        auto choice = choose_controller(file);
        std::filesystem::remove(file);
        ASSERT_TRUE(choice.ok()) << choice.error();
        cfg.controller = *choice;
        const auto loaded = run(cfg, 600);
        cfg.controller = {};
        ASSERT_EQ(loaded.size(), built_in.size());
        for (std::size_t k = 0; k < loaded.size(); ++k) {
          ASSERT_NEAR(loaded[k].u_ctl, built_in[k].u_ctl, 1e-9) << "cycle " << k;
          ASSERT_NEAR(loaded[k].u, built_in[k].u, 1e-9) << "cycle " << k;
          ASSERT_EQ(loaded[k].power_a, built_in[k].power_a) << "cycle " << k;
          ASSERT_EQ(loaded[k].power_b, built_in[k].power_b) << "cycle " << k;
        }
      }
      // And the file is what runs: the same file with Gu 1 % larger commands otherwise.
      auto other = params;
      other.Gu *= 1.01;
      const auto file = temp_file("other.fll", control::to_fll(other));
      cfg.controller = *choose_controller(file);
      std::filesystem::remove(file);
      const auto changed = run(cfg, 600);
      cfg.controller = {};
      double most = 0;
      for (std::size_t k = 0; k < std::min(changed.size(), built_in.size()); ++k)
        most = std::max(most, std::abs(changed[k].u_ctl - built_in[k].u_ctl));
      EXPECT_GT(most, 1e-3);
    }
  }
}

TEST(ControllerChoice, TheExamplesAreWhatNxtloopExportWrites) {
  for (const auto kind : {ExperimentKind::Orientation, ExperimentKind::Path}) {
    const auto params = law_fuzzy_params(config(kind, ControlLaw::Compensated), kind);
    const std::string stem = kExamples + (kind == ExperimentKind::Path ? "fuzzy-pd-path" : "fuzzy-pd-orientation");
    for (const bool fis : {false, true}) {
      std::ifstream in{stem + (fis ? ".fis" : ".fll")};
      std::stringstream text;
      text << in.rdbuf();
      EXPECT_EQ(text.str(), fis ? control::to_fis(params) : control::to_fll(params))
          << stem << ": regenerate with nxtloop export (daemon/examples/controllers/README.md)";
    }
  }
}

TEST(ControllerChoice, TheNineRuleExampleRunsBothExperimentsAt100Hz) {
  auto choice = choose_controller(kExamples + "pd9.fll");
  ASSERT_TRUE(choice.ok()) << choice.error();
  EXPECT_EQ(choice->file->rules(), 9);
  auto cfg = config(ExperimentKind::Orientation, ControlLaw::Compensated);
  cfg.controller = *choice;
  cfg.target_deg = 90;
  const auto turn = run(cfg, 300);
  ASSERT_EQ(turn.size(), 300u);
  // The robot turned to the target and stays there: the last second within 2 degrees.
  EXPECT_GT(std::abs(turn.front().error_deg), 80);
  for (std::size_t k = 200; k < turn.size(); ++k) EXPECT_LE(std::abs(turn[k].error_deg), 2) << k;
  cfg.kind = ExperimentKind::Path;
  bool arrived = false;
  const auto drive = run(cfg, 6000, &arrived);
  EXPECT_TRUE(arrived) << "the path did not reach its last waypoint in 60 s (" << drive.size() << " cycles)";
}

TEST(ControllerChoice, SpecsAndPidGains) {
  EXPECT_EQ(choose_controller("fuzzy-pd")->kind, ControllerKind::FuzzyPd);
  auto pid = choose_controller("pid", "1.5,0,0.02");
  ASSERT_TRUE(pid.ok()) << pid.error();
  EXPECT_EQ((*pid->pid)[0], 1.5);
  EXPECT_EQ((*pid->pid)[2], 0.02);
  EXPECT_FALSE(choose_controller("pid", "1,2").ok());
  EXPECT_FALSE(choose_controller("pid", "1,2,nan").ok());
  EXPECT_FALSE(choose_controller("fuzzy-pd", "1,2,3").ok());
  EXPECT_FALSE(choose_controller("pd").ok());
  EXPECT_FALSE(choose_controller("/no/such/file.fll").ok());
  EXPECT_EQ(describe(*choose_controller(kExamples + "pd9.fll")), "pd9.fll (FLL, 9 rules, evaluated by fuzzylite 6.0)");
}

// The PID's gains (control/gain_limits.hpp): 0 or 1e-6 to 1000 each, as numbers (the
// configuration's pid = [...], the API's) and as --pid's text.
TEST(ControllerChoice, PidGainsOutsideTheirRangesAreRefused) {
  using G = std::array<double, 3>;
  EXPECT_EQ(choose_controller("pid", G{1e308, 1e308, 1e308}).error(),
            "--pid: KP = 1e+308 is outside its range: expected 0, or 1e-06 to 1000");
  EXPECT_EQ(choose_controller("pid", G{1e6, 0, 5e-324}).error(),
            "--pid: KP = 1000000 is outside its range: expected 0, or 1e-06 to 1000");
  EXPECT_EQ(choose_controller("pid", G{1, 0, 5e-324}).error(),
            "--pid: KD = 5e-324 is outside its range: expected 0, or 1e-06 to 1000");
  EXPECT_EQ(choose_controller("pid", G{-1e308, 0, 0}).error(),
            "--pid: KP = -1e+308 is outside its range: expected 0, or 1e-06 to 1000");
  EXPECT_EQ(choose_controller("pid", G{1.5, -0.01, 0}).error(),
            "--pid: KI = -0.01 is outside its range: expected 0, or 1e-06 to 1000");
  EXPECT_EQ(choose_controller("pid", "1,1000.001,0").error(),
            "--pid: KI = 1000.001 is outside its range: expected 0, or 1e-06 to 1000");
  EXPECT_FALSE(choose_controller("pid", "1e-7,0,0").ok());
  for (const G g : {G{1000, 1000, 1000}, G{1e-6, 1e-6, 1e-6}, G{0, 0, 0}, G{1.5, 0, 0.0225}}) {
    auto c = choose_controller("pid", g);
    ASSERT_TRUE(c.ok()) << c.error();
    EXPECT_EQ(*c->pid, g);
  }
}

std::string read_text(const std::string& path) {
  std::ifstream in{path};
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// `text` and comment lines up to `bytes` in all.
std::string padded(std::string text, std::size_t bytes) {
  while (text.size() < bytes) {
    const std::size_t k = std::min<std::size_t>(bytes - text.size(), 500);
    text += k == 1 ? std::string{"\n"} : "#" + std::string(k - 2, '-') + "\n";
  }
  return text;
}

// Both ways in, the file and the API's text, take 16 KiB at most (control::FuzzyliteLimits).
TEST(ControllerChoice, AFileOrATextOver16KiBIsRefused) {
  const std::string pd9 = read_text(kExamples + "pd9.fll");
  EXPECT_TRUE(controller_from_text("at.fll", padded(pd9, 16384)).ok());
  EXPECT_EQ(controller_from_text("big.fll", padded(pd9, 16385)).error(),
            "big.fll: 16385 bytes: a controller's text is at most 16384 bytes (16 KiB)");
  const auto at = temp_file("at.fll", padded(pd9, 16384));
  EXPECT_TRUE(choose_controller(at).ok());
  const auto big = temp_file("big.fll", padded(pd9, 1 << 21));
  EXPECT_EQ(choose_controller(big).error(), big + ": 2097152 bytes: a controller's text is at most 16384 bytes (16 KiB)");
  EXPECT_EQ(load_controller_file(big).error(), big + ": 2097152 bytes: a controller's text is at most 16384 bytes (16 KiB)");
  std::filesystem::remove(at);
  std::filesystem::remove(big);
}

// Issue 24's two files, sent as the API sends them: refused at once, FILE:LINE: the limit.
TEST(ControllerChoice, TheTwoAttacksOfIssue24AreRefusedWithTheirLine) {
  const std::string pd9 = read_text(kExamples + "pd9.fll");
  std::string deep = pd9, formula = "x";
  for (int i = 1; i < 1500; ++i) formula += "+x";
  deep.replace(deep.find("  term: positive Ramp 0 45"), 0, "  term: deep Function " + formula + "\n");
  deep.replace(deep.find("  rule: if error is zero and rate is zero"), 0, "  rule: if error is deep then u is zero\n");
  EXPECT_EQ(controller_from_text("deep.fll", deep).error(),
            "deep.fll:23: term 'deep': a Function's formula of 2999 characters: a formula is at most 256");
  std::string slow = pd9;
  slow.replace(slow.find("WeightedAverage TakagiSugeno"), 28, "Centroid 100000000");
  EXPECT_EQ(controller_from_text("slow.fll", slow).error(),
            "slow.fll:36: defuzzifier Centroid with a resolution of 100000000: the resolution is from 1 to 1000");
}

// nxtloop run, as a user runs it, with a broken file: status 2, one line, FILE:LINE.
TEST(ControllerChoice, BadFilesExitTwoWithOneLine) {
  std::ifstream in{kExamples + "pd9.fll"};
  std::stringstream good;
  good << in.rdbuf();
  auto edit = [&](const std::string& from, const std::string& to) {
    std::string t = good.str();
    const auto at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return t.replace(at, from.size(), to);
  };
  auto cut = [&](const std::string& from, const std::string& to) {
    std::string t = good.str();
    const auto a = t.find(from), b = t.find(to, a);
    return t.erase(a, b - a);
  };
  struct Case {
    const char* name;
    std::string text;
    std::string says;
  };
  const Case cases[] = {
      {"missing-input.fll", cut("InputVariable: rate", "OutputVariable:"), ": no input named 'rate'"},
      {"wrong-name.fll", edit("InputVariable: rate", "InputVariable: speed"), ":24: input 'speed' is not one"},
      {"empty-rules.fll", cut("  rule: if error is negative and rate is negative", "\n# end"), ":44: no rules"},
      {"syntax.fll", edit("term: zero Triangle -45 0 45", "term: zero Triangle -45 0"), ":22: "},
      {"rule-syntax.fll", edit("if error is zero and rate is zero then u is zero", "if error is zero and rate zero then u is zero"),
       ":54: rule 'if error is zero and rate zero then u is zero'"},
      {"slow.fll", edit("defuzzifier: WeightedAverage TakagiSugeno", "defuzzifier: Centroid 100000000"),
       ":36: defuzzifier Centroid with a resolution of 100000000: the resolution is from 1 to 1000"},
      {"deep-rule.fll", edit("if error is zero and rate is zero then u is zero",
                             "if error is zero and rate is zero and error is zero and rate is zero and error is zero and "
                             "rate is zero and error is zero and rate is zero and error is zero and rate is zero and "
                             "error is zero and rate is zero and error is zero and rate is zero and error is zero and "
                             "rate is zero and error is zero then u is zero"),
       ":54: rule 'if error is zero and rate is zero and error is zero"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    const auto file = temp_file(c.name, c.text);
    testing::ChildProcess child{{"/bin/sh", "-c", "exec \"$0\" \"$@\" 2>&1 >/dev/null </dev/null", NXTLOOP_BIN, "run",
                                 "orientation", "--target", "90", "--controller", file}};
    std::vector<std::string> lines;
    while (auto line = child.read_line(60s)) lines.push_back(*line);
    EXPECT_EQ(child.wait(60s), 2);
    ASSERT_EQ(lines.size(), 1u);
    EXPECT_EQ(lines[0].rfind("nxtloop run orientation: " + file, 0), 0u) << lines[0];
    EXPECT_NE(lines[0].find(file + c.says), std::string::npos) << lines[0];
    std::filesystem::remove(file);
  }
}

}  // namespace
}  // namespace nxtloop::daemon

namespace nxtloop::daemon {
namespace {

TEST(Compare, MeasuresAHandMadeRun) {
  ExperimentConfig cfg;
  cfg.rate_hz = 10;
  std::vector<TelemetryRow> rows(5);
  const double errors[] = {90, 30, -4, 1, 0.5};
  for (std::size_t i = 0; i < rows.size(); ++i) {
    rows[i].t_s = 0.1 * static_cast<double>(i);
    rows[i].error_deg = errors[i];
    rows[i].power_a = 50, rows[i].power_b = -50;
  }
  const auto m = measure_run(cfg, rows);
  EXPECT_NEAR(m.settle_s, 0.3, 1e-12);  // within 2 degrees from the fourth row on
  EXPECT_EQ(m.overshoot, 4);
  EXPECT_EQ(m.final_error, 0.5);
  EXPECT_NEAR(m.energy, 100 * 0.1 * 5, 1e-9);  // (|50| + |-50|) for 5 periods of 0.1 s
  // A path: the robot strays 10 cm beside the straight line to (1, 0) and arrives.
  cfg.kind = ExperimentKind::Path;
  cfg.waypoints = {{1, 0}};
  const double xs[] = {0, 0.5, 0.99}, ys[] = {0, 0.1, 0};
  rows.resize(3);
  for (std::size_t i = 0; i < 3; ++i) rows[i].x_m = xs[i], rows[i].y_m = ys[i];
  const auto p = measure_run(cfg, rows);
  EXPECT_NEAR(p.overshoot, 10, 1e-9);
  EXPECT_NEAR(p.final_error, 1, 1e-9);
  EXPECT_NEAR(p.settle_s, 0.2, 1e-12);
}

// nxtloop compare as a user runs it: the paper's controller against the PID.
TEST(Compare, DrawsTheFigureAndTheTableForTheFuzzyPdAgainstThePid) {
  const auto dir = std::filesystem::temp_directory_path() / ("nxtloop-compare-" + std::to_string(::getpid()));
  for (const std::string experiment : {"orientation", "path"}) {
    SCOPED_TRACE(experiment);
    std::vector<std::string> argv{NXTLOOP_BIN, "compare", experiment, "--controllers", "fuzzy-pd,pid",
                                  "--out-dir", dir.string()};
    if (experiment == "orientation") argv.insert(argv.end(), {"--target", "90"});
    testing::ChildProcess child{argv};
    std::vector<std::string> lines;
    while (auto line = child.read_line(120s)) lines.push_back(*line);
    ASSERT_EQ(child.wait(60s), 0);
    std::string all;
    for (const auto& l : lines) all += l + "\n";
    EXPECT_NE(all.find("run 1/2: fuzzy-pd"), std::string::npos) << all;
    EXPECT_NE(all.find("run 2/2: pid"), std::string::npos) << all;
    EXPECT_TRUE(std::filesystem::file_size(dir / "compare.png") > 10000) << all;
    std::ifstream table{dir / "compare.csv"};
    std::string header, fuzzy, pid;
    std::getline(table, header);
    std::getline(table, fuzzy);
    std::getline(table, pid);
    EXPECT_EQ(header, "controller,kind,settle_s,overshoot,final_error,energy,ok,csv");
    EXPECT_EQ(fuzzy.rfind("fuzzy-pd,fuzzy-pd,", 0), 0u) << fuzzy;
    EXPECT_EQ(pid.rfind("pid,pid,", 0), 0u) << pid;
    auto fields = [](const std::string& line) {
      std::vector<std::string> f;
      std::stringstream in{line};
      for (std::string x; std::getline(in, x, ',');) f.push_back(x);
      return f;
    };
    const auto f = fields(fuzzy), p = fields(pid);
    ASSERT_EQ(f.size(), 8u);
    ASSERT_EQ(p.size(), 8u);
    EXPECT_NE(f[5], p[5]) << "the two runs used the same energy: the same controller ran twice?";
    EXPECT_GT(std::stod(f[5]), 10);
    EXPECT_FALSE(f[2].empty()) << "the fuzzy PD did not settle (arrive)";
    EXPECT_EQ(f[6], "1");
    EXPECT_EQ(p[6], "1");
    std::filesystem::remove_all(dir);
  }
}

}  // namespace
}  // namespace nxtloop::daemon
