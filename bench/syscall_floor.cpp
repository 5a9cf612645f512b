// SPDX-License-Identifier: GPL-3.0-or-later
// The floor under nxtloop's whole-process figures: what the system calls of a control
// cycle cost on this machine with nothing else around them. It is the peer the whole-process
// benchmark (bench/whole_process.py) compares nxtloop with, in the same run.
//
//   syscall_floor cycle --tty PATH [--rate 20] [--cycles 200]
//       The path cycle's system calls, as strace shows nxtloop making them over a stream
//       link (direct commands, odometry): clock_nanosleep to an absolute deadline; write
//       READ IO MAP of both motors' records; poll; read the reply; write both SETOUTPUTSTATE
//       in one chunk. The telegrams come from the project's codec, so they are the ones
//       nxtloop sends; the reply is only checked for its length and status. No control,
//       no telemetry, one thread.
//
//   syscall_floor sleepers [--threads 64] [--rate 20] [--seconds 20] [--sleeps 1]
//       N threads, each asleep to absolute deadlines at the rate (phases spread over the
//       period, as robots started one after another are), `--sleeps` waits a cycle (the
//       deadline, then 1.5 ms waits: the in-process emulator's reply delay). Prints the
//       bare timer's lateness histogram (the buckets of nxtloopd's /metrics) and CPU.
//
// Both print CPU per cycle of the whole process (CLOCK_PROCESS_CPUTIME_ID, user + system)
// over the cycles after the first 10 (the cycle mode) or over the whole run less
// thread start (the sleepers mode), and context switches (getrusage).
#include <fcntl.h>
#include <poll.h>
#include <sys/resource.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "protocol/clock.hpp"
#include "protocol/codec.hpp"
#include "protocol/commands.hpp"
#include "protocol/framing.hpp"

namespace {

using namespace nxtloop::protocol;

struct Cost {
  double cpu_s = 0;
  long vcsw = 0, ivcsw = 0;
};

Cost cost_now() {
  Cost c;
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  c.cpu_s = static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  c.vcsw = u.ru_nvcsw;
  c.ivcsw = u.ru_nivcsw;
  return c;
}

void add_ns(timespec& t, long ns) {
  t.tv_nsec += ns;
  while (t.tv_nsec >= 1000000000L) t.tv_nsec -= 1000000000L, ++t.tv_sec;
}

double ms_between(const timespec& a, const timespec& b) {
  return 1e3 * static_cast<double>(b.tv_sec - a.tv_sec) + 1e-6 * static_cast<double>(b.tv_nsec - a.tv_nsec);
}

const char* arg(int argc, char** argv, const char* name, const char* fallback) {
  for (int i = 2; i + 1 < argc; ++i)
    if (std::strcmp(argv[i], name) == 0) return argv[i + 1];
  return fallback;
}

// One framed telegram (2-byte length prefix) appended to out.
template <class Cmd>
void append(std::vector<std::uint8_t>& out, const Cmd& cmd, ReplyRequest reply) {
  std::array<std::uint8_t, kMaxTelegramSize> t{};
  std::array<std::uint8_t, kMaxFrameSize> f{};
  auto n = encode_command(cmd, reply, t);
  if (!n) std::exit(3);
  auto m = frame_telegram(std::span<const std::uint8_t>{t.data(), *n}, f);
  if (!m) std::exit(3);
  out.insert(out.end(), f.begin(), f.begin() + static_cast<std::ptrdiff_t>(*m));
}

int cycle_mode(int argc, char** argv) {
  const char* tty = arg(argc, argv, "--tty", nullptr);
  const double rate = std::atof(arg(argc, argv, "--rate", "20"));
  const long cycles = std::atol(arg(argc, argv, "--cycles", "200"));
  if (tty == nullptr || rate <= 0 || cycles <= 10) {
    std::fprintf(stderr, "syscall_floor cycle: --tty PATH needed; --rate > 0; --cycles > 10\n");
    return 2;
  }
  const int fd = ::open(tty, O_RDWR | O_NOCTTY | O_CLOEXEC);
  if (fd < 0) {
    std::fprintf(stderr, "syscall_floor: cannot open %s: %s\n", tty, std::strerror(errno));
    return 1;
  }
  termios tio{};
  if (tcgetattr(fd, &tio) == 0) {
    cfmakeraw(&tio);
    tcsetattr(fd, TCSANOW, &tio);
  }
  // The path cycle's telegrams: both motors' output records (ports A and B, 32 bytes each
  // from offset 0: the bytes nxtloop asks for, read_output_counters_request), then both
  // SETOUTPUTSTATE without reply.
  std::vector<std::uint8_t> request, command;
  auto read = read_output_counters_request(kPortA, kPortB);
  if (!read) return 3;
  append(request, *read, ReplyRequest::Wanted);
  for (std::uint8_t port : {kPortA, kPortB}) {
    SetOutputState s;
    s.port = port;
    s.power = 20;
    s.mode = 0x03;
    s.regulation = RegulationMode::Idle;
    s.run_state = RunState::Running;
    append(command, s, ReplyRequest::NotWanted);
  }
  // The reply: telegram type, opcode, status, module id (4), count (2), the bytes.
  const std::size_t reply_size = kFramePrefixSize + 3 + 4 + 2 + read->count;
  const long period_ns = static_cast<long>(1e9 / rate);
  timespec deadline{};
  clock_gettime(CLOCK_MONOTONIC, &deadline);
  Cost from{};
  double late_sum = 0, late_max = 0;
  std::array<std::uint8_t, 512> buf{};
  for (long k = 0; k < cycles; ++k) {
    if (k == 10) from = cost_now();
    add_ns(deadline, period_ns);
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &deadline, nullptr);
    timespec woke{};
    clock_gettime(CLOCK_MONOTONIC, &woke);
    const double late = ms_between(deadline, woke);
    late_sum += late, late_max = std::max(late_max, late);
    if (::write(fd, request.data(), request.size()) != static_cast<ssize_t>(request.size())) return 1;
    std::size_t got = 0;
    while (got < reply_size) {
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, 1000) <= 0) {
        std::fprintf(stderr, "syscall_floor: no reply in 1 s at cycle %ld\n", k);
        return 1;
      }
      const ssize_t n = ::read(fd, buf.data() + got, buf.size() - got);
      if (n <= 0) return 1;
      got += static_cast<std::size_t>(n);
    }
    if (buf[2] != 0x02 || buf[4] != 0x00) {
      std::fprintf(stderr, "syscall_floor: unexpected reply (status 0x%02x) at cycle %ld\n", buf[4], k);
      return 1;
    }
    if (::write(fd, command.data(), command.size()) != static_cast<ssize_t>(command.size())) return 1;
  }
  const Cost to = cost_now();
  const double n = static_cast<double>(cycles - 10);
  ::close(fd);
  std::printf("floor cost       %.0f us CPU a cycle (user + system, whole process), %.2f voluntary and %.2f "
              "involuntary context switches a cycle; cycles 10 to %ld; lateness mean %.3f ms, max %.3f ms\n",
              1e6 * (to.cpu_s - from.cpu_s) / n, static_cast<double>(to.vcsw - from.vcsw) / n,
              static_cast<double>(to.ivcsw - from.ivcsw) / n, cycles, late_sum / static_cast<double>(cycles), late_max);
  return 0;
}

int sleepers_mode(int argc, char** argv) {
  const int threads = std::atoi(arg(argc, argv, "--threads", "64"));
  const double rate = std::atof(arg(argc, argv, "--rate", "20"));
  const double seconds = std::atof(arg(argc, argv, "--seconds", "20"));
  const int sleeps = std::atoi(arg(argc, argv, "--sleeps", "1"));
  if (threads < 1 || rate <= 0 || seconds <= 0 || sleeps < 1) {
    std::fprintf(stderr, "syscall_floor sleepers: --threads >= 1, --rate > 0, --seconds > 0, --sleeps >= 1\n");
    return 2;
  }
  std::vector<std::array<std::uint64_t, kLatenessBucketsMs.size() + 1>> hist(static_cast<std::size_t>(threads));
  std::vector<double> worst(static_cast<std::size_t>(threads), 0.0);
  std::vector<std::uint64_t> late_cycles(static_cast<std::size_t>(threads), 0);  // over 10 % of the period
  const long period_ns = static_cast<long>(1e9 / rate);
  const long cycles = static_cast<long>(seconds * rate);
  timespec origin{};
  clock_gettime(CLOCK_MONOTONIC, &origin);
  add_ns(origin, 100000000L);  // every thread is up before the first deadline
  std::atomic<int> started{0};
  std::vector<std::thread> pool;
  for (int i = 0; i < threads; ++i) {
    pool.emplace_back([&, i] {
      started.fetch_add(1);
      timespec deadline = origin;
      add_ns(deadline, period_ns / threads * i);
      auto& h = hist[static_cast<std::size_t>(i)];
      for (long k = 0; k < cycles; ++k) {
        add_ns(deadline, period_ns);
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &deadline, nullptr);
        timespec woke{};
        clock_gettime(CLOCK_MONOTONIC, &woke);
        const double late = ms_between(deadline, woke);
        ++h[lateness_bucket(late)];
        worst[static_cast<std::size_t>(i)] = std::max(worst[static_cast<std::size_t>(i)], late);
        if (late > 100.0 / rate) ++late_cycles[static_cast<std::size_t>(i)];  // ms against 10 % of the period
        for (int s = 1; s < sleeps; ++s) {
          timespec d{0, 1500000L};
          clock_nanosleep(CLOCK_MONOTONIC, 0, &d, nullptr);
        }
      }
    });
  }
  while (started.load() < threads) std::this_thread::yield();
  const Cost from = cost_now();
  for (auto& t : pool) t.join();
  const Cost to = cost_now();
  std::array<std::uint64_t, kLatenessBucketsMs.size() + 1> total{};
  for (const auto& h : hist)
    for (std::size_t b = 0; b < total.size(); ++b) total[b] += h[b];
  const double n = static_cast<double>(threads) * static_cast<double>(cycles);
  std::printf("sleepers         %d threads at %g Hz, %d waits a cycle, %g s: %.2f %% of a core, %.1f us CPU a cycle, "
              "%.2f voluntary switches a cycle\n",
              threads, rate, sleeps, seconds, 100.0 * (to.cpu_s - from.cpu_s) / seconds,
              1e6 * (to.cpu_s - from.cpu_s) / n, static_cast<double>(to.vcsw - from.vcsw) / n);
  std::printf("bare lateness    ");
  for (std::size_t b = 0; b < total.size(); ++b) {
    if (b < kLatenessBucketsMs.size()) std::printf("<=%g ms %llu, ", kLatenessBucketsMs[b], static_cast<unsigned long long>(total[b]));
    else std::printf(">%g ms %llu", kLatenessBucketsMs.back(), static_cast<unsigned long long>(total[b]));
  }
  unsigned long long late = 0;
  for (auto l : late_cycles) late += l;
  std::printf("; worst %.3f ms; late (over 10 %% of the period) %llu of %.0f\n",
              *std::max_element(worst.begin(), worst.end()), late, n);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc >= 2 && std::strcmp(argv[1], "cycle") == 0) return cycle_mode(argc, argv);
  if (argc >= 2 && std::strcmp(argv[1], "sleepers") == 0) return sleepers_mode(argc, argv);
  std::fprintf(stderr,
               "usage: syscall_floor cycle --tty PATH [--rate 20] [--cycles 200]\n"
               "       syscall_floor sleepers [--threads 64] [--rate 20] [--seconds 20] [--sleeps 1]\n");
  return 2;
}
