// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/telemetry.hpp"

#include <fmt/format.h>

#include <linux/futex.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace nxtloop::daemon {

const char* const kTelemetryHeader =
    "cycle,t_s,heading_deg,target_deg,error_deg,rate,u,power_a,power_b,tacho_a,tacho_b,x_m,y_m,"
    "theta_deg,target_x_m,target_y_m,distance_m,late_ms,replies,busy_ms,deadline_s,skipped,fresh,brick_ms,"
    "sample_dt_ms,link_ms,helper_flags";

namespace {
// Not measured in this experiment: an empty cell.
std::string cell(double v) { return std::isnan(v) ? std::string{} : fmt::format("{:.6g}", v); }
}  // namespace

std::string format_row(const TelemetryRow& r) {
  return fmt::format("{},{:.6f},{},{},{},{},{},{:.3f},{:.3f},{},{},{},{},{},{},{},{},{:.3f},{},{:.3f},{:.6f},{},{},{},{},{},{}",
                     r.cycle,
                     r.t_s, cell(r.heading_deg), cell(r.target_deg), cell(r.error_deg), cell(r.rate), cell(r.u),
                     r.power_a, r.power_b, cell(r.tacho_a), cell(r.tacho_b), cell(r.x_m), cell(r.y_m),
                     cell(r.theta_deg), cell(r.target_x_m), cell(r.target_y_m), cell(r.distance_m), r.late_ms,
                     r.replies, r.busy_ms, r.deadline_s, r.skipped, r.fresh < 0 ? std::string{} : std::to_string(r.fresh),
                     cell(r.brick_ms), cell(r.sample_dt_ms), cell(r.link_ms),
                     r.helper_flags < 0 ? std::string{} : std::to_string(r.helper_flags));
}

bool TelemetryRing::try_push(const TelemetryRow& row) noexcept {
  const auto tail = tail_.load(std::memory_order_relaxed);
  if (tail - head_.load(std::memory_order_acquire) == kCapacity) return false;
  std::memcpy(rows_[tail % kCapacity].bytes, &row, sizeof row);
  tail_.store(tail + 1, std::memory_order_release);
  return true;
}

bool TelemetryRing::try_pop(TelemetryRow& row) noexcept {
  const auto head = head_.load(std::memory_order_relaxed);
  if (head == tail_.load(std::memory_order_acquire)) return false;
  std::memcpy(&row, rows_[head % kCapacity].bytes, sizeof row);
  head_.store(head + 1, std::memory_order_release);
  return true;
}

Result<std::unique_ptr<TelemetryWriter>, std::string> TelemetryWriter::open(const std::string& csv_path,
                                                                             Progress progress, bool keep_rows,
                                                                             WakePolicy wake_policy) {
  std::unique_ptr<TelemetryWriter> w{new TelemetryWriter};
  w->keep_rows_ = keep_rows;
  if (!csv_path.empty()) {
    w->csv_ = std::fopen(csv_path.c_str(), "w");
    if (w->csv_ == nullptr) return fmt::format("cannot write {}: {}", csv_path, std::strerror(errno));
    std::fprintf(w->csv_, "%s\n", kTelemetryHeader);
  }
  w->progress_ = std::move(progress);
  w->wake_policy_ = std::move(wake_policy);
  if (keep_rows) w->rows_.reserve(1 << 16);
  w->thread_ = std::thread{[p = w.get()] { p->run(); }};
  return w;
}

TelemetryWriter::~TelemetryWriter() { finish(); }

namespace {
// The futex calls themselves (Linux): std::atomic::wait spins with sched_yield before it
// sleeps, and notify_one cannot tell whether anyone sleeps; these do neither.
void futex_wait(std::atomic<std::uint32_t>& word, std::uint32_t expected) noexcept {
  ::syscall(SYS_futex, reinterpret_cast<std::uint32_t*>(&word), FUTEX_WAIT_PRIVATE, expected, nullptr, nullptr, 0);
}
void futex_wake(std::atomic<std::uint32_t>& word) noexcept {
  ::syscall(SYS_futex, reinterpret_cast<std::uint32_t*>(&word), FUTEX_WAKE_PRIVATE, 1, nullptr, nullptr, 0);
}
}  // namespace

void TelemetryWriter::wake_writer() noexcept {
  unannounced_ = 0;
  wake_.fetch_add(1, std::memory_order_seq_cst);
  // A system call only when the writer sleeps (or is about to: it looks at wake_ again
  // after it says so, and one of the two sees the other).
  if (sleeping_.load(std::memory_order_seq_cst)) futex_wake(wake_);
}

void TelemetryWriter::push(const TelemetryRow& row) noexcept {
  while (!ring_.try_push(row)) {
    wake_writer();  // a full ring: the writer must be running
    std::this_thread::yield();
  }
  if (++unannounced_ >= kWakeRows || row.t_s - announced_t_s_ >= wake_interval()) {
    announced_t_s_ = row.t_s;
    wake_writer();
  }
}

void TelemetryWriter::run() {
  // Background work: where the writers and the control cycles want the same core (hundreds
  // of robots in one service), the cycles go first. Raising one's own nice value needs no
  // privilege; it is this thread's only (Linux: a thread's nice value is its own).
  ::setpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()), 10);
  TelemetryRow row;
  std::size_t since_flush = 0;
  for (;;) {
    // Read the word before draining: a wake-up that comes while draining is not lost.
    const auto seen = wake_.load(std::memory_order_acquire);
    const bool last = done_.load(std::memory_order_acquire);
    bool any = false;
    while (ring_.try_pop(row)) {
      any = true;
      if (keep_rows_) rows_.push_back(row);
      if (csv_) {
        const auto line = format_row(row);
        std::fwrite(line.data(), 1, line.size(), csv_);
        std::fputc('\n', csv_);
        if (++since_flush >= 256) {
          std::fflush(csv_);
          since_flush = 0;
        }
      }
      if (progress_) progress_(row);
    }
    if (any) wakeups_.fetch_add(1, std::memory_order_relaxed);
    if (any && wake_policy_) set_wake_interval(wake_policy_());
    if (last) break;
    // Sleep until the cycle or finish() bumps the word (a spurious return just loops).
    sleeping_.store(true, std::memory_order_seq_cst);
    if (wake_.load(std::memory_order_seq_cst) == seen) futex_wait(wake_, seen);
    sleeping_.store(false, std::memory_order_relaxed);
  }
}

const std::vector<TelemetryRow>& TelemetryWriter::finish() {
  if (!finished_) {
    finished_ = true;
    done_.store(true, std::memory_order_release);
    wake_.fetch_add(1, std::memory_order_seq_cst);
    futex_wake(wake_);
    if (thread_.joinable()) thread_.join();
    if (csv_) {
      std::fflush(csv_);
      std::fclose(csv_);
      csv_ = nullptr;
    }
  }
  return rows_;
}

}  // namespace nxtloop::daemon
