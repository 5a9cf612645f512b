// SPDX-License-Identifier: GPL-3.0-or-later
// The fiber loop (protocol/fiber_loop.hpp): fibers that sleep to one instant share a
// wake-up, a sleep never ends early, a descriptor's wait yields to the other fibers and
// ends when the descriptor is ready or at its timeout, a task's exception reaches the
// caller, and a stream link to a brick works unchanged on a fiber. Counts, not times: the
// real clock is used only to wait, never asserted (the machine's timers are late). A fiber's
// stack: its high-water mark is reported, it can be used to its end, and an overflow kills
// the process with one line that says so (death tests), while any other fault goes on to the
// handling that was there before.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <ostream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "protocol/brick_client.hpp"
#include "protocol/clock.hpp"
#include "protocol/fiber_loop.hpp"
#include "protocol/stream_link.hpp"
#include "tests/support/stream_peer.hpp"

namespace nxtloop::protocol {
namespace {

using namespace std::chrono_literals;

TEST(FiberLoop, FibersThatSleepToOneInstantShareOneWakeUp) {
  FiberLoop loop;
  constexpr int kFibers = 32;
  SteadyClock clock;
  const auto at = clock.now() + 400ms;
  std::atomic<int> asleep{0}, early{0};
  std::vector<std::thread> callers;
  for (int i = 0; i < kFibers; ++i) {
    callers.emplace_back([&] {
      loop.run([&] {
        ++asleep;
        clock.sleep_until(at);
        if (clock.now() < at) ++early;
      });
    });
  }
  while (asleep.load() < kFibers) std::this_thread::sleep_for(1ms);
  const auto before = loop.stats();
  const bool all_asleep_in_time = clock.now() < at - 50ms;
  for (auto& t : callers) t.join();
  const auto after = loop.stats();
  EXPECT_EQ(early.load(), 0);
  EXPECT_EQ(after.spawned, static_cast<std::uint64_t>(kFibers));
  EXPECT_EQ(after.fibers, 0u);
  if (!all_asleep_in_time) GTEST_SKIP() << "the machine took too long to start 32 threads to count the wake-ups";
  // One wake-up for the instant (a wake-up for the last post's eventfd may come late).
  EXPECT_LE(after.wakeups - before.wakeups, 2u);
  EXPECT_EQ(after.resumes - before.resumes, static_cast<std::uint64_t>(kFibers));
}

TEST(FiberLoop, SleepsDueWithinTheCoalescingWindowOfTheFirstShareItsWakeUp) {
  // 24 fibers due 10 us apart (230 us from the first to the last: inside the 250 us window),
  // and 8 more due 5 ms later.
  FiberLoop loop;
  SteadyClock clock;
  const auto at = clock.now() + 400ms;
  std::atomic<int> asleep{0}, early{0};
  std::vector<std::thread> callers;
  for (int i = 0; i < 32; ++i) {
    const auto due = i < 24 ? at + i * 10us : at + 5ms;
    callers.emplace_back([&, due] {
      loop.run([&, due] {
        ++asleep;
        clock.sleep_until(due);
        if (clock.now() < due) ++early;
      });
    });
  }
  while (asleep.load() < 32) std::this_thread::sleep_for(1ms);
  const auto before = loop.stats();
  const bool all_asleep_in_time = clock.now() < at - 50ms;
  for (auto& t : callers) t.join();
  const auto after = loop.stats();
  EXPECT_EQ(early.load(), 0);
  if (!all_asleep_in_time) GTEST_SKIP() << "the machine took too long to start 32 threads to count the wake-ups";
  // One wake-up for the 24, one for the 8 (and one for a late post's eventfd at most; one
  // in all if the machine held the first 5 ms late).
  EXPECT_LE(after.wakeups - before.wakeups, 3u);
}

TEST(FiberLoop, EveryWakeUpItsTimeoutEndedIsInTheTimerLatenessHistogram) {
  FiberLoop loop;
  SteadyClock clock;
  constexpr int kSleeps = 6;
  loop.run([&] {
    for (int i = 0; i < kSleeps; ++i) clock.sleep_for(20ms);
  });
  const auto s = loop.stats();
  std::uint64_t timed = 0;
  for (auto n : s.timer_lateness) timed += n;
  // Each sleep is a wake-up ended by the loop's timeout, counted unless the loop thread was
  // held up 20 ms between the fiber's yield and its own sleep (its instant then passed:
  // not the timer's lateness); the eventfd's wake-ups for the post are not counted.
  EXPECT_GE(timed, static_cast<std::uint64_t>(kSleeps / 2));
  EXPECT_LE(timed, s.wakeups);
  // The buckets and the sum agree: no wake-up was later than its bucket's bound.
  double upper_ms = 0;
  for (std::size_t b = 0; b < kLatenessBucketsMs.size(); ++b)
    upper_ms += kLatenessBucketsMs[b] * static_cast<double>(s.timer_lateness[b]);
  if (s.timer_lateness.back() == 0) {
    EXPECT_LE(1e-6 * static_cast<double>(s.timer_lateness_sum_ns), upper_ms + 1e-9);
  }
}

TEST(FiberLoop, OffAFiberTheHooksDoWhatTheyAlwaysDid) {
  EXPECT_FALSE(on_fiber());
  SteadyClock clock;
  EXPECT_FALSE(fiber_sleep_until(clock.now() + 1ms));
  const auto t = clock.now() + 2ms;
  clock.sleep_until(t);
  EXPECT_GE(clock.now(), t);
  int fds[2];
  ASSERT_EQ(::socketpair(AF_UNIX, SOCK_STREAM, 0, fds), 0);
  pollfd p{fds[0], POLLIN, 0};
  EXPECT_EQ(poll_one(p, 1), 0);
  ASSERT_EQ(::write(fds[1], "x", 1), 1);
  EXPECT_EQ(poll_one(p, 1000), 1);
  EXPECT_TRUE(p.revents & POLLIN);
  ::close(fds[0]);
  ::close(fds[1]);
}

TEST(FiberLoop, AFiberWaitingForADescriptorLetsTheOthersRun) {
  FiberLoop loop;
  int fds[2];
  ASSERT_EQ(::socketpair(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK, 0, fds), 0);
  std::atomic<int> ticks{0};
  std::atomic<bool> got{false};
  std::atomic<int> timed_out{-1};
  int revents = 0;
  std::thread reader{[&] {
    loop.run([&] {
      EXPECT_TRUE(on_fiber());
      pollfd quiet{fds[0], POLLIN, 0};
      timed_out = poll_one(quiet, 20);  // nothing comes: its timeout
      pollfd p{fds[0], POLLIN, 0};
      if (poll_one(p, 10'000) == 1) revents = p.revents;
      got = true;
    });
  }};
  // The reader is in its second wait before the ticker comes: were that wait to block the
  // loop's thread, the ticker could not run (and the test would not end).
  while (timed_out.load() < 0) std::this_thread::sleep_for(1ms);
  std::thread ticker{[&] {
    loop.run([&] {
      SteadyClock clock;
      for (int i = 0; i < 20; ++i) {
        clock.sleep_for(1ms);
        ++ticks;
      }
    });
  }};
  ticker.join();  // ran to its end while the reader waited on the same thread
  EXPECT_EQ(ticks.load(), 20);
  EXPECT_FALSE(got.load());
  ASSERT_EQ(::write(fds[1], "x", 1), 1);
  reader.join();
  EXPECT_EQ(timed_out.load(), 0);
  EXPECT_TRUE(revents & POLLIN);
  ::close(fds[0]);
  ::close(fds[1]);
}

// A descriptor wait that ends by its event leaves its timeout in the loop's heap until due;
// the next run in the same slot must not be woken by it (each wait has its own number).
TEST(FiberLoop, AnEarlierWaitsLeftoverTimeoutDoesNotWakeTheNextFiberInItsSlot) {
  FiberLoop loop;
  int a[2], b[2];
  ASSERT_EQ(::socketpair(AF_UNIX, SOCK_STREAM, 0, a), 0);
  ASSERT_EQ(::socketpair(AF_UNIX, SOCK_STREAM, 0, b), 0);
  ASSERT_EQ(::write(a[1], "x", 1), 1);
  // The first fiber's wait ends at once by its event; its 300 ms timeout stays behind.
  loop.run([&] {
    pollfd p{a[0], POLLIN, 0};
    EXPECT_EQ(poll_one(p, 300), 1);
  });
  // The next one (the same slot: it is free again) waits for a byte that comes after that.
  std::atomic<bool> waiting{false};
  int answered = -1;
  std::thread second{[&] {
    loop.run([&] {
      waiting = true;
      pollfd p{b[0], POLLIN, 0};
      answered = poll_one(p, 10'000);
    });
  }};
  while (!waiting.load()) std::this_thread::sleep_for(1ms);
  std::this_thread::sleep_for(600ms);  // past the first wait's timeout
  ASSERT_EQ(::write(b[1], "y", 1), 1);
  second.join();
  EXPECT_EQ(answered, 1);  // woken by its byte, not by the first wait's timeout (0)
  for (int fd : {a[0], a[1], b[0], b[1]}) ::close(fd);
}

// Each descriptor wait that ends by its event leaves its timeout behind; 500 of them do not
// stay in the loop's heap (they are dropped once they outnumber the fibers four to one).
TEST(FiberLoop, TimeoutsLeftBehindByDescriptorWaitsDoNotPileUp) {
  FiberLoop loop;
  int fds[2];
  ASSERT_EQ(::socketpair(AF_UNIX, SOCK_STREAM, 0, fds), 0);
  std::uint64_t most = 0;
  loop.run([&] {
    SteadyClock clock;
    for (int i = 0; i < 500; ++i) {
      ASSERT_EQ(::write(fds[1], "x", 1), 1);
      pollfd p{fds[0], POLLIN, 0};
      ASSERT_EQ(poll_one(p, 60'000), 1);  // at once, by its byte: its minute-long timeout stays
      char c;
      ASSERT_EQ(::read(fds[0], &c, 1), 1);
      most = std::max(most, loop.stats().timers);
    }
    const auto t = clock.now() + 5ms;
    clock.sleep_until(t);  // the loop still keeps time with the heap pruned under it
    EXPECT_GE(clock.now(), t);
  });
  EXPECT_GT(most, 0u);
  EXPECT_LE(most, 65u);  // without the pruning: 500
  ::close(fds[0]);
  ::close(fds[1]);
}

TEST(FiberLoop, ATasksExceptionReachesTheCallerAndTheLoopGoesOn) {
  FiberLoop loop;
  EXPECT_THROW(loop.run([] { throw std::runtime_error("boom"); }), std::runtime_error);
  int nested = 0;
  loop.run([&] {
    loop.run([&] { nested = on_fiber() ? 1 : 2; });  // on a fiber: at once, inline
  });
  EXPECT_EQ(nested, 1);
  EXPECT_EQ(loop.stats().fibers, 0u);
}

TEST(FiberLoop, AStreamLinkTalksToABrickFromAFiber) {
  int fds[2];
  ASSERT_EQ(::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, fds), 0);
  // GETBATTERYLEVEL answers 9000 mV, after a pause (the fiber waits for it on the loop).
  testing::StreamPeer peer{UniqueFd{fds[1]}, [](std::span<const std::uint8_t> req) -> std::vector<testing::Bytes> {
                             std::this_thread::sleep_for(5ms);
                             if (req.size() >= 2 && req[1] == 0x0b) return {testing::Bytes{0x02, 0x0b, 0x00, 0x28, 0x23}};
                             return {};
                           }};
  StreamLink link{UniqueFd{fds[0]}, "socketpair"};
  EXPECT_TRUE(link.waits_cooperatively());
  FiberLoop loop;
  int mv = 0;
  std::uint64_t wakeups_before = loop.stats().wakeups;
  loop.run([&] {
    SteadyClock clock;
    BrickClient client{link, ClientOptions{Milliseconds{2000}, &clock}};
    for (int i = 0; i < 5; ++i) {
      auto r = client.get_battery_level();
      ASSERT_TRUE(r.ok()) << r.error().message();
      mv = r->millivolts;
    }
  });
  EXPECT_EQ(mv, 9000);
  EXPECT_EQ(peer.requests(), 5);
  EXPECT_GE(loop.stats().wakeups - wakeups_before, 5u);  // each reply woke the loop, not a thread of the link's
}

// ---- The stack ----

#if defined(__SANITIZE_ADDRESS__)
#define NXTLOOP_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define NXTLOOP_TEST_ASAN 1
#endif
#endif
#ifdef NXTLOOP_TEST_ASAN
constexpr std::size_t kStackScale = 4;  // FiberLoop gives each fiber four times the stack asked for
#else
constexpr std::size_t kStackScale = 1;
#endif

// Writes `bytes` of this frame's stack (alloca: on the real stack under the sanitizer too,
// never on its fake stack).
[[gnu::noinline]] void use_stack(std::size_t bytes) {
  auto* p = static_cast<volatile char*>(__builtin_alloca(bytes));
  for (std::size_t i = 0; i < bytes; ++i) p[i] = 1;
}

TEST(FiberLoop, ReportsTheDeepestAnyFinishedFibersStackWent) {
  FiberLoop loop;
  EXPECT_EQ(loop.stats().stack_bytes, kDefaultFiberStackBytes * kStackScale);
  EXPECT_EQ(loop.stats().stack_high_water, 0u);
  loop.run([] {});
  const auto shallow = loop.stats().stack_high_water;
  EXPECT_GT(shallow, 0u);  // the fiber's own record and first frames, at the top
  EXPECT_LT(shallow, 16u * 1024 * kStackScale);
  loop.run([] { use_stack(64 * 1024); });
  const auto deep = loop.stats().stack_high_water;
  EXPECT_GE(deep, 64u * 1024);
  EXPECT_LT(deep, 64u * 1024 + 16u * 1024 * kStackScale);
  loop.run([] {});
  EXPECT_EQ(loop.stats().stack_high_water, deep);  // the deepest yet, not the last
  FiberLoop::Stats sum;
  sum += loop.stats();
  sum += FiberLoop{}.stats();
  EXPECT_EQ(sum.stack_high_water, deep);  // the largest of the loops', not their sum
}

// The guard is below the lowest usable byte: all of the stack asked for is there.
TEST(FiberLoop, AFiberCanUseItsWholeStack) {
  FiberLoop loop{"whole-stack", 128 * 1024};
  const std::size_t bytes = loop.stats().stack_bytes;
  EXPECT_EQ(bytes, 128u * 1024 * kStackScale);
  loop.run([&] { use_stack(bytes - 8 * 1024); });  // the record and the frames above take less than 8 KiB
  EXPECT_GE(loop.stats().stack_high_water, bytes - 8 * 1024);
  EXPECT_LE(loop.stats().stack_high_water, bytes);
}

// ---- Faults (death tests: each runs in a child of its own) ----

// Recurses until the stack runs out: 1 KiB a frame (under the guard's 64 KiB: the fault is
// in the guard), and the call cannot be made a loop of (its frame is read after it).
[[gnu::noinline]] int recurse_forever(volatile int* depth) {
  volatile char frame[1024];
  frame[0] = static_cast<char>(*depth);
  frame[sizeof frame - 1] = frame[0];
  *depth = *depth + 1;
  if (*depth > 0) return recurse_forever(depth) + frame[sizeof frame - 1];
  return frame[0];
}

// A page that faults when read, in no fiber's stack.
volatile int* faulting_page() {
  void* p = ::mmap(nullptr, 4096, PROT_NONE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (p == MAP_FAILED) std::abort();
  return static_cast<volatile int*>(p);
}

void say(const char* line) {
  if (::write(STDERR_FILENO, line, std::strlen(line)) < 0) {}
}

void no_core() { ::prctl(PR_SET_DUMPABLE, 0, 0, 0, 0); }  // the children die; no core files

// What a child wrote to stderr lacks `text` (and holds `marker`, so that it is the child's).
class HoldsButLacks : public ::testing::MatcherInterface<const std::string&> {
 public:
  HoldsButLacks(std::string marker, std::string text) : marker_(std::move(marker)), text_(std::move(text)) {}
  bool MatchAndExplain(const std::string& s, ::testing::MatchResultListener*) const override {
    return s.find(marker_) != std::string::npos && s.find(text_) == std::string::npos;
  }
  void DescribeTo(std::ostream* os) const override { *os << "holds '" << marker_ << "' and lacks '" << text_ << "'"; }

 private:
  std::string marker_, text_;
};
::testing::Matcher<const std::string&> holds_but_lacks(const char* marker, const char* text) {
  return ::testing::MakeMatcher(new HoldsButLacks{marker, text});
}

// How the process dies of a SIGSEGV left to the default: killed by the signal; under
// AddressSanitizer its handler (the previous one) reports and exits 1, or aborts (SIGABRT)
// when ASAN_OPTIONS has abort_on_error=1, as scripts/test sets it.
#ifdef NXTLOOP_TEST_ASAN
const auto kDiesOfTheFault = [](int status) {
  return (WIFEXITED(status) && WEXITSTATUS(status) == 1) || (WIFSIGNALED(status) && WTERMSIG(status) == SIGABRT);
};
#else
const auto kDiesOfTheFault = ::testing::KilledBySignal(SIGSEGV);
#endif

// A loop whose one fiber recurses without end.
void overflow(const std::string& loop_name, std::size_t stack_bytes, std::string_view fiber_name) {
  no_core();
  FiberLoop loop{loop_name, stack_bytes};
  loop.run(
      [] {
        volatile int depth = 0;
        recurse_forever(&depth);
      },
      fiber_name);
}

TEST(FiberLoopDeathTest, AFiberThatRecursesWithoutEndKillsTheProcessWithALineThatSaysSo) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(overflow("deep-loop", kDefaultFiberStackBytes, "student-7"), kDiesOfTheFault,
              "nxtloop: fiber 'student-7' overflowed its [0-9]+ KiB stack \\(fault at 0x[0-9a-f]+\\): the process stops");
  // Unnamed: the loop's name and the fiber's number; the size is the one in use.
  EXPECT_DEATH(overflow("deep-loop", 64 * 1024, {}),
               "fiber 'deep-loop#1' overflowed its " + std::to_string(64 * kStackScale) + " KiB stack");
}

TEST(FiberLoopDeathTest, AFaultOutsideAnyFibersGuardGetsTheDefaultHandling) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  // On the thread that made the loop (its handler is installed by then).
  EXPECT_EXIT(
      {
        no_core();
        FiberLoop loop;
        volatile int* page = faulting_page();
        say("faulting now\n");
        (void)*page;
      },
      kDiesOfTheFault, holds_but_lacks("faulting now", "overflowed its"));
  // On a fiber, at an address that is not its guard.
  EXPECT_EXIT(
      {
        no_core();
        FiberLoop loop;
        volatile int* page = faulting_page();
        loop.run([page] {
          say("faulting now\n");
          (void)*page;
        });
      },
      kDiesOfTheFault, holds_but_lacks("faulting now", "overflowed its"));
}

// A handler installed before the first loop gets every fault with its own siginfo: one
// elsewhere at once, a fiber's overflow after the line.
volatile void* g_expected_addr = nullptr;
void previous_handler(int, siginfo_t* info, void*) {
  const bool same = g_expected_addr == nullptr || info->si_addr == g_expected_addr;
  const char* line = same ? "previous handler: the fault, with its address\n" : "previous handler: another address\n";
  say(line);
  ::_exit(3);
}
void install_previous_handler() {
  struct sigaction sa {};
  sa.sa_sigaction = previous_handler;
  sa.sa_flags = SA_SIGINFO | SA_ONSTACK;  // on the alternate stack: the overflow's stack is gone
  sigemptyset(&sa.sa_mask);
  ::sigaction(SIGSEGV, &sa, nullptr);
}

TEST(FiberLoopDeathTest, AHandlerInstalledBeforeTheLoopStillGetsTheFaults) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(
      {
        no_core();
        install_previous_handler();
        FiberLoop loop;
        volatile int* page = faulting_page();
        g_expected_addr = page;
        loop.run([page] { (void)*page; });
      },
      ::testing::ExitedWithCode(3), "previous handler: the fault, with its address");
  EXPECT_EXIT(
      {
        install_previous_handler();
        overflow("deep-loop", kDefaultFiberStackBytes, "student-8");
      },
      ::testing::ExitedWithCode(3), "fiber 'student-8' overflowed its .*previous handler: the fault");
}

}  // namespace
}  // namespace nxtloop::protocol
