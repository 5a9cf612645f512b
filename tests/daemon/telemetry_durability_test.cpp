// SPDX-License-Identifier: GPL-3.0-or-later
// The telemetry CSV's durability (issue 16): rows reach the kernel within a second of the
// rows' time without waiting for the end; a write the kernel refuses (a file size limit, a
// full device) leaves no torn row, does not stop the rows' producer, and resumes when the
// kernel accepts again; a torn tail is mended. Real kernel refusals: RLIMIT_FSIZE (EFBIG)
// and /dev/full (ENOSPC); each gtest case runs in its own process under ctest, so the
// limit is this test's alone.
#include "daemon/loop/telemetry.hpp"

#include <sys/resource.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>
#include <thread>

namespace nxtloop::daemon {
namespace {

using namespace std::chrono_literals;

std::filesystem::path temp_dir(const std::string& name) {
  const auto d = std::filesystem::temp_directory_path() / ("nxtloop-" + name + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

std::string slurp(const std::filesystem::path& p) {
  std::ifstream f{p, std::ios::binary};
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

std::size_t lines(const std::string& text) { return static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n')); }

TelemetryRow row_at(std::uint64_t i, double period_s) {
  TelemetryRow r;
  r.cycle = i;
  r.t_s = static_cast<double>(i) * period_s;
  r.heading_deg = 45.0;
  return r;
}

template <class Pred>
bool eventually(Pred p, std::chrono::milliseconds bound = 20s) {
  const auto end = std::chrono::steady_clock::now() + bound;
  while (std::chrono::steady_clock::now() < end) {
    if (p()) return true;
    std::this_thread::sleep_for(5ms);
  }
  return p();
}

TEST(TelemetryDurability, RowsReachTheFileWithinASecondOfRowsWithoutFinish) {
  const auto dir = temp_dir("durable");
  const auto csv = (dir / "r.csv").string();
  auto w = TelemetryWriter::open(csv, {}, false, [] { return TelemetryWriter::kIdleWakeSeconds; });
  ASSERT_TRUE(w) << w.error();
  // 10 s of rows at 50 Hz, pushed as fast as the producer can: the writer's wake-ups follow
  // the rows' time, so whatever the host's speed, all but the last second's rows are due.
  const std::uint64_t n = 500;
  for (std::uint64_t i = 0; i < n; ++i) (*w)->push(row_at(i, 0.02));
  const std::uint64_t due = n - 50;
  ASSERT_TRUE(eventually([&] { return (*w)->csv_counters().rows_written >= due; }));
  // Read as a killed process would leave it: no finish, no close.
  const auto text = slurp(csv);
  EXPECT_GE(lines(text), due + 1);  // the header and the due rows
  EXPECT_EQ(text.back(), '\n');
  (*w)->finish();
  EXPECT_EQ(lines(slurp(csv)), n + 1);
  EXPECT_EQ((*w)->csv_counters().rows_lost, 0u);
  std::filesystem::remove_all(dir);
}

struct StatusLog {
  std::mutex m;
  std::vector<std::pair<bool, std::string>> calls;
  TelemetryWriter::CsvStatus callback() {
    return [this](bool ok, const std::string& msg) {
      std::lock_guard lock{m};
      calls.emplace_back(ok, msg);
    };
  }
  std::size_t size() {
    std::lock_guard lock{m};
    return calls.size();
  }
};

TEST(TelemetryDurability, AFileSizeLimitStopsTheCsvWithoutATornRowAndItResumes) {
  const auto dir = temp_dir("fsize");
  const auto csv = (dir / "r.csv").string();
  ::signal(SIGXFSZ, SIG_IGN);  // EFBIG instead of the signal
  rlimit old{};
  ::getrlimit(RLIMIT_FSIZE, &old);
  rlimit small = old;
  small.rlim_cur = 20000;  // bytes: about a hundred rows
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
  StatusLog log;
  auto w = TelemetryWriter::open(csv, {}, false, [] { return 0.1; }, log.callback());
  ASSERT_TRUE(w) << w.error();
  std::uint64_t i = 0;
  // Push until the kernel refuses; the producer is never held.
  for (; i < 2000 && log.size() == 0; ++i) {
    (*w)->push(row_at(i, 0.01));
    if (i % 10 == 0) std::this_thread::sleep_for(1ms);
  }
  ASSERT_TRUE(eventually([&] { return log.size() >= 1; }));
  {
    std::lock_guard lock{log.m};
    EXPECT_FALSE(log.calls[0].first);
    EXPECT_NE(log.calls[0].second.find("File too large"), std::string::npos) << log.calls[0].second;
  }
  // What is in the file now is whole rows only, within the limit.
  const auto cut = slurp(csv);
  EXPECT_LE(cut.size(), 20000u);
  EXPECT_EQ(cut.back(), '\n');
  // The limit lifted (space freed): the writer tries again within a second and resumes,
  // with the rows it kept meanwhile.
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &old), 0);
  for (; log.size() < 2 && i < 100000; ++i) {
    (*w)->push(row_at(i, 0.01));
    std::this_thread::sleep_for(1ms);
  }
  ASSERT_EQ(log.size(), 2u);
  {
    std::lock_guard lock{log.m};
    EXPECT_TRUE(log.calls[1].first) << log.calls[1].second;
  }
  (*w)->finish();
  EXPECT_EQ(lines(slurp(csv)), i + 1);
  EXPECT_EQ((*w)->csv_counters().rows_lost, 0u);
  EXPECT_GE((*w)->csv_counters().write_errors, 1u);
  std::filesystem::remove_all(dir);
}

TEST(TelemetryDurability, AFullDeviceIsReportedAndTheRowsStillFlow) {
  const auto dir = temp_dir("full");
  const auto csv = dir / "r.csv";
  std::filesystem::create_symlink("/dev/full", csv);
  StatusLog log;
  int progressed = 0;
  auto w = TelemetryWriter::open(csv.string(), [&](const TelemetryRow&) { ++progressed; }, false, [] { return 0.1; },
                                 log.callback());
  ASSERT_TRUE(w) << w.error();
  for (std::uint64_t i = 0; i < 200; ++i) (*w)->push(row_at(i, 0.01));
  (*w)->finish();
  EXPECT_EQ(progressed, 200);  // the live view goes on
  ASSERT_GE(log.size(), 1u);
  EXPECT_NE(log.calls[0].second.find("No space left on device"), std::string::npos) << log.calls[0].second;
  EXPECT_EQ((*w)->csv_counters().rows_lost, 200u);  // counted, not silently gone
  // Without a status callback (nxtloop run), a file that cannot be written fails at open.
  auto strict = TelemetryWriter::open((dir / "no" / "such" / "dir.csv").string(), {});
  ASSERT_FALSE(strict);
  EXPECT_NE(strict.error().find("No such file or directory"), std::string::npos) << strict.error();
  std::filesystem::remove_all(dir);
}

TEST(TelemetryDurability, AnUnwritableFolderIsRetriedUntilItCanBeMade) {
  const auto dir = temp_dir("nodir");
  const auto blocker = dir / "runs";
  { std::ofstream{blocker} << "a file where the folder should be"; }
  const auto csv = (blocker / "r.csv").string();
  StatusLog log;
  auto w = TelemetryWriter::open(csv, {}, false, [] { return 0.05; }, log.callback());
  ASSERT_TRUE(w) << w.error();
  ASSERT_EQ(log.size(), 1u);
  EXPECT_NE(log.calls[0].second.find("Not a directory"), std::string::npos) << log.calls[0].second;
  std::uint64_t i = 0;
  for (; i < 50; ++i) (*w)->push(row_at(i, 0.01));
  std::filesystem::remove(blocker);
  for (; log.size() < 2 && i < 100000; ++i) {
    (*w)->push(row_at(i, 0.01));
    std::this_thread::sleep_for(1ms);
  }
  (*w)->finish();
  ASSERT_EQ(log.size(), 2u);
  EXPECT_TRUE(log.calls[1].first);
  EXPECT_EQ(lines(slurp(csv)), i + 1);  // every row, the ones from before the folder too
  std::filesystem::remove_all(dir);
}

TEST(TelemetryDurability, AFileDeletedWhileWrittenIsMadeAgainAndItsRowsCountedLost) {
  const auto dir = temp_dir("deleted");
  const auto runs = dir / "runs";
  const auto csv = (runs / "r.csv").string();
  StatusLog log;
  auto w = TelemetryWriter::open(csv, {}, false, [] { return 0.05; }, log.callback());
  ASSERT_TRUE(w) << w.error();
  std::uint64_t i = 0;
  for (; i < 100; ++i) (*w)->push(row_at(i, 0.01));
  ASSERT_TRUE(eventually([&] { return (*w)->csv_counters().rows_written >= 90; }));
  const auto in_old_file = (*w)->csv_counters().rows_written;
  std::filesystem::remove_all(runs);  // a teacher cleans up the folder mid-run
  for (; log.size() < 2 && i < 100000; ++i) {
    (*w)->push(row_at(i, 0.01));
    std::this_thread::sleep_for(1ms);
  }
  (*w)->finish();
  ASSERT_EQ(log.size(), 2u);
  EXPECT_NE(log.calls[0].second.find("was deleted while written"), std::string::npos) << log.calls[0].second;
  EXPECT_TRUE(log.calls[1].first);
  // The new file: a header and every row from the one that found the deletion on.
  const auto text = slurp(csv);
  EXPECT_EQ(text.rfind("cycle,t_s,", 0), 0u);
  const auto counters = (*w)->csv_counters();
  EXPECT_GE(counters.rows_lost, in_old_file);  // the old file's rows (a batch may follow the count)
  EXPECT_EQ(lines(text) - 1 + counters.rows_lost, i);  // none lost silently, none twice
  std::filesystem::remove_all(dir);
}

TEST(TelemetryDurability, ATornTailIsMended) {
  const auto dir = temp_dir("torn");
  { std::ofstream{dir / "a.csv"} << "h\n1,2\n3,"; }
  { std::ofstream{dir / "b.csv"} << "h\n1,2\n"; }
  { std::ofstream{dir / "c.txt"} << "not a csv"; }
  const auto mended = repair_torn_files(dir.string());
  ASSERT_EQ(mended.size(), 1u);
  EXPECT_NE(mended[0].find("a.csv: cut a torn last row (2 bytes)"), std::string::npos) << mended[0];
  EXPECT_EQ(slurp(dir / "a.csv"), "h\n1,2\n");
  EXPECT_EQ(slurp(dir / "b.csv"), "h\n1,2\n");
  EXPECT_EQ(slurp(dir / "c.txt"), "not a csv");
  EXPECT_TRUE(repair_torn_files((dir / "missing").string()).empty());
  std::filesystem::remove_all(dir);
}

// One drain for many writers (the classroom service): every row of every writer reaches its
// file, the drain's wake-ups are the interval's and not the rows' (16 writers cost one
// wake-up a batch between them), and finish() takes what the drain has not.
TEST(TelemetryDrain, ManyWritersShareOneThreadsWakeUpsAndLoseNoRow) {
  const auto dir = temp_dir("drain");
  TelemetryDrain drain;
  constexpr int kWriters = 16;
  constexpr std::uint64_t kRows = 300;
  std::vector<std::unique_ptr<TelemetryWriter>> writers;
  std::atomic<std::uint64_t> seen{0};
  for (int w = 0; w < kWriters; ++w) {
    auto opened = TelemetryWriter::open((dir / ("w" + std::to_string(w) + ".csv")).string(),
                                        [&](const TelemetryRow&) { ++seen; }, /*keep_rows=*/false,
                                        [] { return 0.1; }, [](bool, const std::string&) {}, &drain);
    ASSERT_TRUE(opened.ok()) << opened.error();
    writers.push_back(std::move(*opened));
  }
  const auto wakeups_before = drain.wakeups();
  // 300 rows each, pushed in bursts of 50 with pauses, as cycles would.
  for (std::uint64_t i = 0; i < kRows; ++i) {
    for (auto& w : writers) w->push(row_at(i, 0.01));
    if (i % 50 == 49) std::this_thread::sleep_for(30ms);
  }
  ASSERT_TRUE(eventually([&] { return seen.load() >= kWriters * kRows / 2; }));  // the drain runs by itself
  for (auto& w : writers) w->finish();
  EXPECT_EQ(seen.load(), kWriters * kRows);
  for (int w = 0; w < kWriters; ++w) {
    EXPECT_EQ(lines(slurp(dir / ("w" + std::to_string(w) + ".csv"))), kRows + 1) << w;  // the header and every row
    EXPECT_EQ(writers[w]->csv_counters().rows_lost, 0u);
  }
  // 4800 rows: a writer thread each woken every few rows would be hundreds of wake-ups.
  EXPECT_LT(drain.wakeups() - wakeups_before, 200u);
  std::filesystem::remove_all(dir);
}

TEST(TelemetryDrain, AWriterHalfARingBehindWakesTheDrainBeforeItsInterval) {
  const auto dir = temp_dir("drain-half");
  TelemetryDrain drain;
  std::atomic<std::uint64_t> seen{0};
  // An interval of an hour: only the ring half full can wake the drain in this test.
  auto opened = TelemetryWriter::open((dir / "busy.csv").string(), [&](const TelemetryRow&) { ++seen; },
                                      /*keep_rows=*/false, [] { return 3600.0; }, [](bool, const std::string&) {},
                                      &drain);
  ASSERT_TRUE(opened.ok());
  auto& w = **opened;
  std::this_thread::sleep_for(50ms);  // the drain has seen the writer and sleeps its hour
  const std::uint64_t rows = TelemetryRing::kCapacity / 2 + 2 * TelemetryWriter::kWakeRows;  // never full
  for (std::uint64_t i = 0; i < rows; ++i) w.push(row_at(i, 0.001));
  EXPECT_TRUE(eventually([&] { return seen.load() >= TelemetryRing::kCapacity / 2; }));
  w.finish();
  EXPECT_EQ(seen.load(), rows);
  EXPECT_EQ(w.csv_counters().rows_lost, 0u);
  EXPECT_EQ(lines(slurp(dir / "busy.csv")), rows + 1);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace nxtloop::daemon
