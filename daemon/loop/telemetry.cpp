// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/loop/telemetry.hpp"

#include <fmt/format.h>

#include <fcntl.h>
#include <linux/futex.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>

namespace nxtloop::daemon {

const char* const kTelemetryHeader =
    "cycle,t_s,heading_deg,target_deg,error_deg,rate,u,power_a,power_b,tacho_a,tacho_b,x_m,y_m,"
    "theta_deg,target_x_m,target_y_m,distance_m,late_ms,replies,busy_ms,deadline_s,skipped,fresh,brick_ms,"
    "sample_dt_ms,link_ms,helper_flags,error_in_deg,u_ctl";

namespace {

// A writer's or the drain's thread is background work (nice 10): where it and the control
// cycles want the same core (hundreds of robots in one service), the cycles go first, but
// the rows still get a share (SCHED_IDLE, tried for the drain, would starve them on a busy
// PC, and with them the CSV's half-second durability). Raising one's own nice value needs
// no privilege; it is this thread's only (Linux: a thread's nice value is its own).
void run_in_background() noexcept { ::setpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()), 10); }

// Not measured in this experiment: an empty cell.
std::string cell(double v) { return std::isnan(v) ? std::string{} : fmt::format("{:.6g}", v); }
}  // namespace

std::string format_row(const TelemetryRow& r) {
  return fmt::format("{},{:.6f},{},{},{},{},{},{:.3f},{:.3f},{},{},{},{},{},{},{},{},{:.3f},{},{:.3f},{:.6f},{},{},{},{},{},{},{},{}",
                     r.cycle,
                     r.t_s, cell(r.heading_deg), cell(r.target_deg), cell(r.error_deg), cell(r.rate), cell(r.u),
                     r.power_a, r.power_b, cell(r.tacho_a), cell(r.tacho_b), cell(r.x_m), cell(r.y_m),
                     cell(r.theta_deg), cell(r.target_x_m), cell(r.target_y_m), cell(r.distance_m), r.late_ms,
                     r.replies, r.busy_ms, r.deadline_s, r.skipped, r.fresh < 0 ? std::string{} : std::to_string(r.fresh),
                     cell(r.brick_ms), cell(r.sample_dt_ms), cell(r.link_ms),
                     r.helper_flags < 0 ? std::string{} : std::to_string(r.helper_flags), cell(r.error_in_deg),
                     cell(r.u_ctl));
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
                                                                             WakePolicy wake_policy, CsvStatus on_csv,
                                                                             TelemetryDrain* drain) {
  std::unique_ptr<TelemetryWriter> w{new TelemetryWriter};
  w->keep_rows_ = keep_rows;
  w->csv_path_ = csv_path;
  w->on_csv_ = std::move(on_csv);
  if (!csv_path.empty()) {
    if (const auto why = w->open_csv(); !why.empty()) {
      if (!w->on_csv_) return why;
      w->csv_failed(why);
    }
  }
  w->progress_ = std::move(progress);
  w->wake_policy_ = std::move(wake_policy);
  if (keep_rows) w->rows_.reserve(1 << 16);
  w->drain_ = drain;
  if (drain) {
    drain->add(w.get());
  } else {
    w->thread_ = std::thread{[p = w.get()] { p->run(); }};
  }
  return w;
}

std::string TelemetryWriter::open_csv() {
  if (on_csv_) {
    // The service's log_dir may come (back) later: made here, each try.
    std::error_code ec;
    const auto dir = std::filesystem::path{csv_path_}.parent_path();
    if (!dir.empty()) std::filesystem::create_directories(dir, ec);
  }
  fd_ = ::open(csv_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) return fmt::format("cannot write {}: {}", csv_path_, std::strerror(errno));
  header_written_ = false;
  committed_ = 0;
  rows_in_file_ = 0;
  return write_pending();  // the header at least
}

void TelemetryWriter::csv_failed(const std::string& why) {
  write_errors_.fetch_add(1, std::memory_order_relaxed);
  retry_at_ = std::chrono::steady_clock::now() + std::chrono::seconds{1};
  if (csv_ok_ && on_csv_) on_csv_(false, why);
  csv_ok_ = false;
}

// Hands the pending rows to the kernel, whole rows only, at the end of what is whole.
// Returns what failed, or nothing.
std::string TelemetryWriter::write_pending() {
  const auto put = [&](const char* data, std::size_t size, std::size_t& done) -> int {
    done = 0;
    while (done < size) {
      const auto n = ::pwrite(fd_, data + done, size - done, static_cast<off_t>(committed_ + done));
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) return n < 0 ? errno : ENOSPC;
      done += static_cast<std::size_t>(n);
    }
    return 0;
  };
  std::size_t done = 0;
  // A file deleted while written (its folder removed, a log rotation) would take the rows
  // into an inode nobody can read: seen here, it is closed, its rows counted lost, and a new
  // file is made at the same path on the next try.
  if (struct stat st{}; fd_ >= 0 && ::fstat(fd_, &st) == 0 && st.st_nlink == 0) {
    ::close(fd_);
    fd_ = -1;
    rows_lost_.fetch_add(rows_in_file_, std::memory_order_relaxed);
    const auto lost = rows_in_file_;
    rows_in_file_ = 0;
    return fmt::format("{} was deleted while written ({} rows with it)", csv_path_, lost);
  }
  if (!header_written_) {
    const std::string header = std::string{kTelemetryHeader} + "\n";
    if (const int e = put(header.data(), header.size(), done); e != 0) {
      if (::ftruncate(fd_, 0) != 0) {}
      return fmt::format("cannot write {}: {}", csv_path_, std::strerror(e));
    }
    committed_ = header.size();
    header_written_ = true;
  }
  if (pending_.empty()) return {};
  const int e = put(pending_.data(), pending_.size(), done);
  // What reached the file in whole rows stays; a torn row is cut off.
  std::size_t whole = done;
  if (done < pending_.size()) {
    const auto nl = done == 0 ? std::string::npos : pending_.rfind('\n', done - 1);
    whole = nl == std::string::npos ? 0 : nl + 1;
  }
  const auto rows = static_cast<std::uint64_t>(std::count(pending_.begin(), pending_.begin() + static_cast<long>(whole), '\n'));
  committed_ += whole;
  pending_.erase(0, whole);
  pending_rows_ -= rows;
  rows_in_file_ += rows;
  rows_written_.fetch_add(rows, std::memory_order_relaxed);
  if (e != 0) {
    if (::ftruncate(fd_, static_cast<off_t>(committed_)) != 0) {}
    return fmt::format("cannot write {}: {}", csv_path_, std::strerror(e));
  }
  return {};
}

TelemetryWriter::~TelemetryWriter() { finish(); }

namespace {
// The futex calls themselves (Linux): std::atomic::wait spins with sched_yield before it
// sleeps, and notify_one cannot tell whether anyone sleeps; these do neither.
void futex_wait(std::atomic<std::uint32_t>& word, std::uint32_t expected, const timespec* timeout = nullptr) noexcept {
  ::syscall(SYS_futex, reinterpret_cast<std::uint32_t*>(&word), FUTEX_WAIT_PRIVATE, expected, timeout, nullptr, 0);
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
  if (drain_) {
    // A full ring (the drain held up 25 s at 20 Hz by a file that does not answer): the row
    // is counted lost, not waited for. The cycle runs on a fiber loop with other robots,
    // which a wait here would stop (the service's CSV is best effort: control does not stop
    // for a disk).
    if (!ring_.try_push(row)) {
      rows_lost_.fetch_add(1, std::memory_order_relaxed);
      drain_->wake();
      return;
    }
    // Half a ring behind (a drain held up by a slow disk): asked again every 64 rows.
    if (ring_.size() >= TelemetryRing::kCapacity / 2 && ++unannounced_ % kWakeRows == 0) drain_->wake();
    return;
  }
  while (!ring_.try_push(row)) {
    wake_writer();  // a full ring: the writer must be running
    std::this_thread::yield();
  }
  if (++unannounced_ >= kWakeRows || row.t_s - announced_t_s_ >= wake_interval()) {
    announced_t_s_ = row.t_s;
    wake_writer();
  }
}

// After each batch: the rows to the file, or (while the file fails) another try once a second.
void TelemetryWriter::flush_csv(bool last) {
  if (csv_path_.empty()) return;
  if (!csv_ok_ && !last && std::chrono::steady_clock::now() < retry_at_) return;
  const auto why = fd_ < 0 ? open_csv() : write_pending();
  if (!why.empty()) return csv_failed(why);
  if (!csv_ok_) {
    csv_ok_ = true;
    if (on_csv_) on_csv_(true, fmt::format("writing {} again", csv_path_));
  }
}

void TelemetryWriter::run() {
  run_in_background();
  for (;;) {
    // Read the word before draining: a wake-up that comes while draining is not lost.
    const auto seen = wake_.load(std::memory_order_acquire);
    const bool last = done_.load(std::memory_order_acquire);
    drain_batch(last);
    if (last) break;
    // Sleep until the cycle or finish() bumps the word (a spurious return just loops).
    sleeping_.store(true, std::memory_order_seq_cst);
    if (wake_.load(std::memory_order_seq_cst) == seen) futex_wait(wake_, seen);
    sleeping_.store(false, std::memory_order_relaxed);
  }
}

bool TelemetryWriter::drain_batch(bool last) {
  TelemetryRow row;
  bool any = false;
  while (ring_.try_pop(row)) {
    any = true;
    if (keep_rows_) rows_.push_back(row);
    if (!csv_path_.empty()) {
      if (pending_.size() < kMaxPendingBytes) {
        pending_ += format_row(row);
        pending_ += '\n';
        ++pending_rows_;
      } else {
        rows_lost_.fetch_add(1, std::memory_order_relaxed);
      }
    }
    if (progress_) progress_(row);
  }
  if (any || last) flush_csv(last);
  if (any) wakeups_.fetch_add(1, std::memory_order_relaxed);
  if (any && wake_policy_) set_wake_interval(wake_policy_());
  return any;
}

const std::vector<TelemetryRow>& TelemetryWriter::finish() {
  if (!finished_) {
    finished_ = true;
    done_.store(true, std::memory_order_release);
    if (drain_) {
      // Off the drain (after its pass, if one is on), then the rest here.
      drain_->remove(this);
      drain_batch(true);
    } else {
      wake_.fetch_add(1, std::memory_order_seq_cst);
      futex_wake(wake_);
      if (thread_.joinable()) thread_.join();
    }
    if (fd_ >= 0) {
      // Where a delayed write fails (a full disk found at writeback, EIO), it is said here.
      // (EINVAL, EROFS: a file that cannot be synced, a pipe or a device; nothing lost.)
      int synced = ::fdatasync(fd_) == 0 ? 0 : errno;
      if (synced == EINVAL || synced == EROFS) synced = 0;
      const int closed = ::close(fd_) == 0 ? 0 : errno;
      fd_ = -1;
      if (synced != 0 || closed != 0) {
        csv_failed(fmt::format("cannot sync {}: {}", csv_path_, std::strerror(synced != 0 ? synced : closed)));
      }
    }
    // Rows that never reached the file are lost now.
    rows_lost_.fetch_add(pending_rows_, std::memory_order_relaxed);
    pending_rows_ = 0;
  }
  return rows_;
}

TelemetryDrain::TelemetryDrain() {
  thread_ = std::thread{[this] { run(); }};
}

TelemetryDrain::~TelemetryDrain() {
  {
    std::lock_guard lock{mutex_};
    stop_ = true;
  }
  wake();
  if (thread_.joinable()) thread_.join();
}

void TelemetryDrain::add(TelemetryWriter* w) {
  {
    std::lock_guard lock{mutex_};
    writers_.push_back(w);
  }
  wake();  // its interval may be shorter than the one the drain sleeps now
}

void TelemetryDrain::remove(TelemetryWriter* w) {
  std::lock_guard lock{mutex_};
  writers_.erase(std::remove(writers_.begin(), writers_.end(), w), writers_.end());
}

void TelemetryDrain::wake() noexcept {
  word_.fetch_add(1, std::memory_order_seq_cst);
  futex_wake(word_);
}

void TelemetryDrain::run() {
  run_in_background();
  for (;;) {
    const auto seen = word_.load(std::memory_order_acquire);
    double interval = 0;
    {
      std::lock_guard lock{mutex_};
      if (stop_) return;
      for (auto* w : writers_) {
        w->drain_batch(false);
        const double i = w->wake_interval();
        if (interval == 0 || i < interval) interval = i;
      }
    }
    // No writer: asleep until one comes. Otherwise the shortest interval, or a wake().
    if (interval <= 0) {
      futex_wait(word_, seen);
    } else {
      const auto ns = static_cast<long long>(interval * 1e9);
      const timespec ts{static_cast<time_t>(ns / 1'000'000'000), static_cast<long>(ns % 1'000'000'000)};
      futex_wait(word_, seen, &ts);
    }
    wakeups_.fetch_add(1, std::memory_order_relaxed);
  }
}

Result<std::size_t, std::string> repair_torn_tail(const std::string& csv_path) {
  const int fd = ::open(csv_path.c_str(), O_RDWR | O_CLOEXEC);
  if (fd < 0) return fmt::format("cannot open {}: {}", csv_path, std::strerror(errno));
  struct stat st{};
  ::fstat(fd, &st);
  const auto size = static_cast<std::size_t>(st.st_size);
  // Back from the end to the last newline, a block at a time.
  std::size_t end = size;
  char block[4096];
  while (end > 0) {
    const std::size_t from = end > sizeof block ? end - sizeof block : 0;
    const auto n = ::pread(fd, block, end - from, static_cast<off_t>(from));
    if (n <= 0) break;
    const auto* nl = static_cast<const char*>(::memrchr(block, '\n', static_cast<std::size_t>(n)));
    if (nl != nullptr) {
      end = from + static_cast<std::size_t>(nl - block) + 1;
      break;
    }
    end = from;
  }
  std::size_t cut = size - end;
  if (cut > 0 && ::ftruncate(fd, static_cast<off_t>(end)) != 0) {
    const std::string why = std::strerror(errno);
    ::close(fd);
    return fmt::format("cannot mend {}: {}", csv_path, why);
  }
  ::close(fd);
  return cut;
}

std::vector<std::string> repair_torn_files(const std::string& dir) {
  std::vector<std::string> lines;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator{dir, ec}) {
    if (!e.is_regular_file(ec) || e.path().extension() != ".csv") continue;
    auto cut = repair_torn_tail(e.path().string());
    if (!cut) {
      lines.push_back(cut.error());
    } else if (*cut > 0) {
      lines.push_back(fmt::format("{}: cut a torn last row ({} bytes)", e.path().string(), *cut));
    }
  }
  return lines;
}

}  // namespace nxtloop::daemon
