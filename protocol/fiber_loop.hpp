// SPDX-License-Identifier: GPL-3.0-or-later
// One thread that runs many robots' loops as fibers (stackful coroutines, Boost.Context):
// where a thread per robot wakes the kernel's scheduler for every wait of every robot, the
// fiber loop sleeps once (epoll_pwait2) until the earliest of all its fibers' waits is due
// and then runs every fiber whose wait is over, one after another, with a switch in user
// space (tens of nanoseconds, no system call) between them. Robots whose deadlines fall on
// the same instant (daemon/loop/deadline_grid.hpp) then cost one wake-up between them. A
// wake-up for a timed wait is put off by at most 250 us to take with it the timed waits due
// just after the first: the in-process emulated brick's replies (sleeps on the clock),
// spread by the time each robot took to send, then come on one or two. (A stream link's
// reply is a descriptor event: it wakes the loop when it arrives.)
//
// The code that runs on a fiber is the ordinary blocking code of the links and the loop:
// it waits only through the two hooks below, which yield to the loop when called on one
// of its fibers and block the thread as usual anywhere else.
//
//   SteadyClock::sleep_until -> fiber_sleep_until   (deadlines, the emulated link's replies)
//   poll of one descriptor   -> poll_one            (stream links: tty, rfcomm, tcp)
//
// A link that waits any other way (libusb's synchronous transfers) must not run on a fiber:
// Link::waits_cooperatively() says which do. A wait allocates nothing once the loop's heap
// of timers has grown to its high-water mark: one entry a timed wait outstanding, and the
// timeouts that descriptor waits ended by their events left behind (dropped in one pass
// when they outnumber the fibers four to one).
//
// A fiber's stack is a fixed mapping with 64 KiB of PROT_NONE guard below its lowest usable
// byte (address space only: nothing is committed for it), so that a recursion without end
// faults there rather than writing into the next mapping. The first FiberLoop installs,
// once for the process, a SIGSEGV/SIGBUS handler that runs on the loop thread's alternate
// signal stack (the faulting stack is the one that overflowed): a fault in a live fiber's
// guard prints one line to stderr ("nxtloop: fiber 'NAME' overflowed its 256 KiB stack
// (fault at 0x...): the process stops") and the fault then goes on to the handling that
// was there before (the default: a core, death by SIGSEGV); any other fault goes to that
// handling unchanged (a previous SA_SIGINFO handler, such as AddressSanitizer's, is called
// with the fault's own siginfo).
#pragma once

#include <poll.h>

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>

#include "protocol/clock.hpp"

namespace nxtloop::protocol {

// Each fiber's stack, by default (x4 under AddressSanitizer). Sized from a measurement: the
// deepest a fiber's stack went (Stats::stack_high_water) in a whole classroom run (set-up,
// the link's probe, the laws' clones of the controller, 200 cycles against the in-process
// emulated brick, the motors' stop; orientation and path alike) with a fuzzylite controller
// at every limit of control/fuzzylite_controller.hpp (FuzzyliteLimits: 32 terms a
// variable, 128 rules, antecedents 16 levels deep over Function terms 16 levels deep,
// Centroid 156) was 22 648 bytes, its evaluation alone 20 168 (the nine-rule example
// pd9.fll's whole run: 9 784); GCC 12, RelWithDebInfo, x86-64, Debian's fuzzylite 6.0. An
// AddressSanitizer Debug build: 31 912 and 23 240 bytes of its 1 MiB. 256 KiB is 11 times
// the deepest: kept (the margin asked for is 4 times). To measure again: build and run
// fiber_stack_tests (tests/daemon/fiber_stack_test.cpp prints the figures, and fails if
// one reaches a quarter of the stack).
inline constexpr std::size_t kDefaultFiberStackBytes = 256 * 1024;

class FiberLoop {
 public:
  // Starts the loop's thread (named `name` for top -H); `stack_bytes` is each fiber's stack
  // (mapped with a guard below it, committed only as it is touched).
  explicit FiberLoop(std::string name = "nxtloop-fibers", std::size_t stack_bytes = kDefaultFiberStackBytes);
  // Waits for every fiber to return, then ends the thread.
  ~FiberLoop();
  FiberLoop(const FiberLoop&) = delete;
  FiberLoop& operator=(const FiberLoop&) = delete;

  // Runs `task` on a new fiber of this loop and blocks the calling thread (on a futex: no
  // wake-ups) until it returns; an exception it throws is thrown here. Called on one of
  // this loop's fibers, runs `task` at once instead. `fiber_name` names the fiber in the
  // line printed if it overflows its stack (cut to 47 bytes); empty: the loop's name and
  // the fiber's number ("nxtloop-fibers#12").
  void run(const std::function<void()>& task, std::string_view fiber_name = {});

  struct Stats {
    std::uint64_t wakeups = 0;  // returns from the loop's wait (epoll_pwait2)
    std::uint64_t resumes = 0;  // fibers resumed
    std::uint64_t fibers = 0;   // running now
    std::uint64_t spawned = 0;  // since the start
    std::uint64_t timers = 0;   // in the loop's heap at its last wait, stale ones included
    // The wake-ups its timeout ended (no descriptor ready), by how late the thread got back
    // past the instant it asked for, in the buckets of kLatenessBucketsMs (clock.hpp), and
    // their sum in ns: the bare timer's lateness, measured on the loop's own thread in the
    // same run as the robots' (a cycle later than this was made late by the loop's work).
    // Left out: waits whose instant had passed before the loop came to sleep (the loop was
    // busy: that lateness is its own work's) and waits on the epoll_wait fallback (its
    // timeout is rounded up to a millisecond).
    std::array<std::uint64_t, kLatenessBucketsMs.size() + 1> timer_lateness{};
    std::uint64_t timer_lateness_sum_ns = 0;
    // Each fiber's usable stack, bytes (page-rounded; x4 under AddressSanitizer).
    std::uint64_t stack_bytes = 0;
    // The deepest any finished fiber's stack went, bytes from its top: read when the fiber
    // ends, from the lowest page the kernel mapped for it (mincore) and, in that page, the
    // lowest byte that is not zero (a fresh mapping is all zeros: the kernel's own paint).
    // A deepest frame that wrote only zeros reads up to a page shallower than it was.
    std::uint64_t stack_high_water = 0;
    // Another loop's figures, added (a service of several loops shows their sum; the stack's
    // figures are the largest of the loops').
    Stats& operator+=(const Stats& o) noexcept {
      wakeups += o.wakeups, resumes += o.resumes, fibers += o.fibers, spawned += o.spawned, timers += o.timers;
      for (std::size_t b = 0; b < timer_lateness.size(); ++b) timer_lateness[b] += o.timer_lateness[b];
      timer_lateness_sum_ns += o.timer_lateness_sum_ns;
      stack_bytes = stack_bytes > o.stack_bytes ? stack_bytes : o.stack_bytes;
      stack_high_water = stack_high_water > o.stack_high_water ? stack_high_water : o.stack_high_water;
      return *this;
    }
  };
  Stats stats() const noexcept;

  struct Impl;  // fiber_loop.cpp's alone

 private:
  std::unique_ptr<Impl> impl_;
};

// True on a fiber of a FiberLoop (on its thread, between its switches).
bool on_fiber() noexcept;
// On a fiber: yields until t (never returns before it) and answers true. Elsewhere answers
// false at once and the caller sleeps as it would have.
bool fiber_sleep_until(Clock::time_point t);
// poll(2) of one descriptor (timeout_ms < 0: no limit): on a fiber the loop's epoll waits
// for it and the fiber yields; elsewhere it is ::poll. Answers as poll does (1 with
// p.revents set, 0 on timeout, -1 with errno).
int poll_one(pollfd& p, int timeout_ms);

}  // namespace nxtloop::protocol
