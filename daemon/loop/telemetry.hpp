// SPDX-License-Identifier: GPL-3.0-or-later
// What each control cycle leaves behind, and the way it leaves: the cycle pushes a fixed-size
// row into a single-producer single-consumer ring (no heap, no lock, no I/O); a writer
// thread drains it into the CSV file and a live progress line, and keeps the rows for the
// summary.
//
// The CSV's durability: each batch the writer drains (at least once per second of the rows'
// time) is handed to the kernel in whole rows, so a process killed outright (SIGKILL) loses
// at most the rows of the last second; the file is synced (fdatasync) and closed when the
// run ends. A write that fails or falls short is cut back to the last whole row
// (ftruncate): no torn row is left by a failed write. The kernel itself may cut a write
// that a SIGKILL interrupts at a page boundary; repair_torn_tail() mends such a file, and
// nxtloopd runs it over its log_dir at start.
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <type_traits>
#include <vector>

#include "protocol/result.hpp"

namespace nxtloop::daemon {

inline constexpr double kNotMeasured = std::numeric_limits<double>::quiet_NaN();

struct TelemetryRow {
  std::uint64_t cycle = 0;
  double t_s = 0;
  double heading_deg = kNotMeasured;
  double target_deg = kNotMeasured;
  double error_deg = kNotMeasured;
  double rate = kNotMeasured;
  double u = kNotMeasured;
  double power_a = 0;
  double power_b = 0;
  double tacho_a = kNotMeasured;
  double tacho_b = kNotMeasured;
  double x_m = kNotMeasured;
  double y_m = kNotMeasured;
  double theta_deg = kNotMeasured;
  double target_x_m = kNotMeasured;
  double target_y_m = kNotMeasured;
  double distance_m = kNotMeasured;
  double late_ms = 0;
  std::uint32_t replies = 0;
  double busy_ms = 0;  // how long the cycle's reads and writes took: 1000 / busy_ms is the rate the link allows
  double deadline_s = 0;      // when the cycle was due (t_s is when its reading arrived)
  std::uint32_t skipped = 0;  // deadlines skipped before this cycle (it started over a period late)
  int fresh = -1;             // 1: a new reading this cycle; 0: the previous one again; -1: none
  // With the brick helper (kNotMeasured without): the sample's brick time, the brick time
  // since the previous sample the loop used, how long the sample took to reach the host
  // (its arrival less its brick time, on a clock offset estimated from the fastest sample
  // seen; protocol/helper/CONTRACT.md), and its flags.
  double brick_ms = kNotMeasured;
  double sample_dt_ms = kNotMeasured;
  double link_ms = kNotMeasured;
  int helper_flags = -1;
  // What the controller was fed as its error (error_deg under the paper's law; under the
  // compensated one, the error predicted to when the command acts) and what it answered,
  // before the law's limits (u is after them). control/controller.hpp.
  double error_in_deg = kNotMeasured;
  double u_ctl = kNotMeasured;
  // Not in the CSV: the wall clock's time when the cycle handed the row over (seconds since
  // 1970), which the service's telemetry carries so that a subscriber can time its delay.
  double unix_s = 0;
  // Not in the CSV: the cycle's reply was lost or garbled (run_loop.hpp is_lost_reply).
  int lost_reply = 0;
};

// The CSV header, in the column order of issue 5.
extern const char* const kTelemetryHeader;
std::string format_row(const TelemetryRow& row);

// A bounded single-producer single-consumer queue of rows. 512 rows are 5 s at 100 Hz, 25 s
// at 20 Hz: the writer (or the drain) takes the rows at least twice a second, so the ring
// fills only if it is stalled that long (a disk that does not answer). The ring is touched
// whole when it is made (128 KiB), so that no cycle takes a page fault on first writing a
// page of it (a fault on the fiber loop's thread holds up every robot behind it).
class TelemetryRing {
 public:
  static constexpr std::size_t kCapacity = 512;
  TelemetryRing() : rows_{new Slot[kCapacity]} { std::memset(rows_.get(), 0, kCapacity * sizeof(Slot)); }
  // False when full; the producer then waits (a row is never dropped).
  bool try_push(const TelemetryRow& row) noexcept;
  bool try_pop(TelemetryRow& row) noexcept;
  // Rows in the ring (from the producer: at least this many).
  std::size_t size() const noexcept {
    return tail_.load(std::memory_order_relaxed) - head_.load(std::memory_order_acquire);
  }

 private:
  struct Slot {
    alignas(TelemetryRow) unsigned char bytes[sizeof(TelemetryRow)];  // zeros until pushed
  };
  static_assert(std::is_trivially_copyable_v<TelemetryRow>);
  std::unique_ptr<Slot[]> rows_;
  alignas(64) std::atomic<std::size_t> head_{0};  // next to pop
  alignas(64) std::atomic<std::size_t> tail_{0};  // next to push
};

class TelemetryDrain;

// Consumes rows on its own thread (or a TelemetryDrain's): CSV (if a path is given),
// progress, and the kept rows.
class TelemetryWriter {
 public:
  using Progress = std::function<void(const TelemetryRow&)>;

  // Opens the CSV (and writes its header) before the run starts, so that a bad path fails
  // the run before any motor moves.
  // keep_rows: keep every row for the summary (a run); a long-running service keeps none,
  // so that its memory stays flat.
  // wake_policy, if given, is asked after each batch for the next wake_interval() (who
  // watches the rows decides how fresh they must be: the classroom service).
  using WakePolicy = std::function<double()>;
  // on_csv, if given, makes the CSV best effort (the classroom service: control does not
  // stop for a disk): a file that cannot be opened or written, or is deleted while written
  // (its rows then counted lost), does not fail the run; the
  // writer keeps the rows it could not write (up to kMaxPendingBytes, then counts the rest
  // as lost), tries again at most once a second, and calls on_csv(ok, message) from its
  // thread each time the file stops or resumes. Without it, a file that cannot be opened
  // fails open() (nxtloop run: before any motor moves).
  using CsvStatus = std::function<void(bool ok, const std::string& message)>;
  // drain, if given, consumes the rows on its thread (one for every robot of a service)
  // instead of a thread of the writer's own.
  static Result<std::unique_ptr<TelemetryWriter>, std::string> open(const std::string& csv_path, Progress progress,
                                                                     bool keep_rows = true, WakePolicy wake_policy = {},
                                                                     CsvStatus on_csv = {},
                                                                     TelemetryDrain* drain = nullptr);
  static constexpr std::size_t kMaxPendingBytes = 4u << 20;  // about 20 000 rows
  struct CsvCounters {
    std::uint64_t rows_written = 0, rows_lost = 0, write_errors = 0;
  };
  CsvCounters csv_counters() const noexcept {
    return {rows_written_.load(std::memory_order_relaxed), rows_lost_.load(std::memory_order_relaxed),
            write_errors_.load(std::memory_order_relaxed)};
  }
  ~TelemetryWriter();

  // From the control cycle: never blocks unless the writer is a full ring behind, and
  // never allocates. The writer sleeps on a futex until the cycle wakes it, once per
  // kWakeRows rows or wake_interval() of the rows' time, whichever comes first (by default
  // every 25 rows at 100 Hz, every 5 at 20 Hz), and the cycle makes the system call
  // only when the writer does sleep. Each wake-up is two context switches, which on this
  // kind of machine cost more than the cycle's arithmetic: batching is what keeps the
  // writer's share of a cycle small.
  //
  // With a TelemetryDrain the cycle wakes nothing: the drain's thread takes every writer's
  // rows in one wake-up (the cycle wakes it only when its ring is half full), and a row
  // that finds the ring full is counted lost (csv_counters().rows_lost) instead of waited for.
  void push(const TelemetryRow& row) noexcept;
  static constexpr std::uint32_t kWakeRows = 64;  // a sixteenth of the ring
  // The default: a progress line refreshed four times a second.
  static constexpr double kDefaultWakeSeconds = 0.25;
  // When nothing reads the rows before the end (no progress line, nobody watching).
  static constexpr double kIdleWakeSeconds = 1.0;
  // How stale the progress callback's newest row may be, in the rows' time; from any
  // thread (the classroom service shortens it while a dashboard streams the robot's rows,
  // 20 a second, and lengthens it again when nobody watches).
  void set_wake_interval(double seconds) noexcept { wake_seconds_.store(seconds, std::memory_order_relaxed); }
  double wake_interval() const noexcept { return wake_seconds_.load(std::memory_order_relaxed); }
  // How many times the writer thread has woken to find rows (for the benchmarks).
  std::uint64_t wakeups() const noexcept { return wakeups_.load(std::memory_order_relaxed); }
  // Drains everything, flushes and closes the CSV; idempotent. Returns the kept rows.
  const std::vector<TelemetryRow>& finish();

 private:
  friend class TelemetryDrain;
  TelemetryWriter() = default;
  void run();
  // Takes the rows in the ring (CSV, progress, kept rows); answers whether there were any.
  bool drain_batch(bool last);
  TelemetryRing ring_;
  TelemetryDrain* drain_ = nullptr;
  // The CSV, written by the writer thread only.
  std::string open_csv();       // "" or what failed
  std::string write_pending();  // "" or what failed
  void flush_csv(bool last);
  void csv_failed(const std::string& why);
  std::string csv_path_;
  int fd_ = -1;
  bool header_written_ = false;
  std::string pending_;            // whole rows not yet in the file
  std::uint64_t pending_rows_ = 0;
  std::uint64_t committed_ = 0;    // bytes of whole rows in the file
  std::uint64_t rows_in_file_ = 0; // rows in the file now open
  CsvStatus on_csv_;
  bool csv_ok_ = true;
  std::chrono::steady_clock::time_point retry_at_{};
  std::atomic<std::uint64_t> rows_written_{0}, rows_lost_{0}, write_errors_{0};
  Progress progress_;
  WakePolicy wake_policy_;
  std::vector<TelemetryRow> rows_;
  bool keep_rows_ = true;
  std::atomic<bool> done_{false};
  // The futex word: the cycle bumps it to wake the writer.
  std::atomic<std::uint32_t> wake_{0};
  std::atomic<bool> sleeping_{false};  // the writer is in (or entering) its futex wait
  std::atomic<std::uint64_t> wakeups_{0};
  std::atomic<double> wake_seconds_{kDefaultWakeSeconds};
  // The cycle's side of the batching (only the cycle's thread touches these).
  std::uint32_t unannounced_ = 0;
  double announced_t_s_ = -1e300;
  void wake_writer() noexcept;
  std::thread thread_;
  bool finished_ = false;
};

// One thread that consumes the rows of many writers (the classroom service's robots): it
// sleeps while no writer is open, and otherwise wakes at the shortest of their wake
// intervals and takes every writer's rows in that one wake-up, so that N robots cost the
// host one writer's wake-ups, not N. (A thread per writer, woken by its cycles, would wake
// N times as often: on a machine where a wake-up costs tens of microseconds, most of what
// an unwatched robot costs beyond its cycles; bench/README.md.)
class TelemetryDrain {
 public:
  TelemetryDrain();
  // Every writer on it must have finished.
  ~TelemetryDrain();
  TelemetryDrain(const TelemetryDrain&) = delete;
  TelemetryDrain& operator=(const TelemetryDrain&) = delete;
  // Wake-ups of the drain's thread so far (for the benchmarks).
  std::uint64_t wakeups() const noexcept { return wakeups_.load(std::memory_order_relaxed); }

 private:
  friend class TelemetryWriter;
  void add(TelemetryWriter* w);
  void remove(TelemetryWriter* w);
  void wake() noexcept;
  void run();
  std::mutex mutex_;  // held over a pass: a writer is never taken by two threads at once
  std::vector<TelemetryWriter*> writers_;
  bool stop_ = false;
  std::atomic<std::uint32_t> word_{0};
  std::atomic<std::uint64_t> wakeups_{0};
  std::thread thread_;
};

// A CSV whose last line has no newline (a write cut short by SIGKILL or a power cut) is cut
// back to its last whole row. Returns the bytes cut (0: the file was whole), or what failed.
Result<std::size_t, std::string> repair_torn_tail(const std::string& csv_path);
// repair_torn_tail over every *.csv in a folder (missing folder: nothing to do); one line
// per file mended, for the log.
std::vector<std::string> repair_torn_files(const std::string& dir);

}  // namespace nxtloop::daemon
