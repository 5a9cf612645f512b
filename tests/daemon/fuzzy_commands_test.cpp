// SPDX-License-Identifier: GPL-3.0-or-later
// `nxtloop fuzzy`, `surface` and `export`.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <sstream>

#include "daemon/cli/fuzzy_commands.hpp"

namespace nxtloop::daemon {
namespace {

std::string slurp(std::FILE* f) {
  std::string s;
  std::rewind(f);
  char buf[4096];
  while (std::fgets(buf, sizeof buf, f) != nullptr) s += buf;
  return s;
}

struct Run {
  int status;
  std::string out, err;
};

Run fuzzy(const std::string& input, control::FuzzyPdMethod m = control::FuzzyPdMethod::ClosedForm) {
  std::istringstream in{input};
  std::FILE* out = std::tmpfile();
  std::FILE* err = std::tmpfile();
  Run r{run_fuzzy({360, 360, 20, 2, 0.5}, m, in, out, err), "", ""};
  r.out = slurp(out), r.err = slurp(err);
  std::fclose(out), std::fclose(err);
  return r;
}

TEST(FuzzyCommand, PrintsOneLineOfSeventeenDigitsPerInputLine) {
  auto r = fuzzy("90 0\n10 -2\n  -5\t3  \n");
  EXPECT_EQ(r.status, 0);
  EXPECT_EQ(r.out, "90\n33.92307692307692\n-13.64516129032258\n");
  EXPECT_EQ(fuzzy("10 -2\n", control::FuzzyPdMethod::Rules).out.substr(0, 12), "33.923076923");
}

TEST(FuzzyCommand, ALineThatIsNotTwoNumbersIsAnErrorNamingIt) {
  for (const char* bad : {"1 2\nfoo\n", "1 2\n3\n", "1 2\n3 4 5\n", "1 2\n\n", "1 2\n3x 4\n"}) {
    auto r = fuzzy(bad);
    EXPECT_EQ(r.status, 2) << bad;
    EXPECT_EQ(r.err.rfind("nxtloop fuzzy: line 2: ", 0), 0u) << r.err;
  }
}

TEST(FuzzyCommand, InfinityAndNanAreNumbers) {
  auto r = fuzzy("inf -inf\nnan 0\n1e300 0\n");
  EXPECT_EQ(r.status, 0);
  EXPECT_EQ(r.out, "0\nnan\n90\n");
}

TEST(SurfaceCommand, WritesTheGrid) {
  const std::string csv = "/tmp/nxtloop-surface-" + std::to_string(::getpid()) + ".csv";
  SurfaceOptions o;
  o.points = 11;
  o.csv = csv;
  std::FILE* out = std::tmpfile();
  EXPECT_EQ(run_surface({360, 360, 20, 2, 0.5}, control::FuzzyPdMethod::ClosedForm, o, out, stderr), 0);
  std::fclose(out);
  std::ifstream f{csv};
  std::string line;
  int lines = 0;
  std::getline(f, line);
  EXPECT_EQ(line, "e,r,E,R,u");
  while (std::getline(f, line)) ++lines;
  EXPECT_EQ(lines, 121);
  ::unlink(csv.c_str());
}

TEST(ExportCommand, WritesFllAndFisAndRefusesOtherFormats) {
  std::FILE* out = std::tmpfile();
  EXPECT_EQ(run_export({360, 360, 20, 2, 0.5}, "fll", "", out, stderr), 0);
  const auto fll = slurp(out);
  EXPECT_NE(fll.find("aggregation: none"), std::string::npos);
  EXPECT_NE(fll.find("conjunction: Minimum"), std::string::npos);
  EXPECT_NE(fll.find("defuzzifier: WeightedAverage TakagiSugeno"), std::string::npos);
  std::fclose(out);
  out = std::tmpfile();
  EXPECT_EQ(run_export({360, 360, 20, 2, 0.5}, "fis", "", out, stderr), 0);
  EXPECT_NE(slurp(out).find("DefuzzMethod='wtaver'"), std::string::npos);
  std::fclose(out);
  std::FILE* err = std::tmpfile();
  EXPECT_EQ(run_export({360, 360, 20, 2, 0.5}, "json", "", stdout, err), 2);
  std::fclose(err);
}

}  // namespace
}  // namespace nxtloop::daemon
