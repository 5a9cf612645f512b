// SPDX-License-Identifier: GPL-3.0-or-later
#include "protocol/fiber_loop.hpp"

#include <boost/context/fiber.hpp>
#include <boost/context/protected_fixedsize_stack.hpp>

#include <pthread.h>
#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <exception>
#include <mutex>
#include <stdexcept>
#include <system_error>
#include <thread>
#include <vector>

// AddressSanitizer must be told when the stack changes under it (it keeps a shadow of each
// stack, and a "fake stack" per fiber for use-after-return): the switch annotations of
// <sanitizer/common_interface_defs.h>, around every switch below.
#if defined(__SANITIZE_ADDRESS__)
#define NXTLOOP_ASAN_FIBERS 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define NXTLOOP_ASAN_FIBERS 1
#endif
#endif
#ifdef NXTLOOP_ASAN_FIBERS
#include <sanitizer/common_interface_defs.h>
#endif

namespace nxtloop::protocol {

namespace ctx = boost::context;

namespace {

struct Completion {
  std::mutex mutex;
  std::condition_variable cv;
  bool done = false;
  std::exception_ptr error;
};

struct Fiber {
  ctx::fiber self;  // the fiber, while it is suspended
  ctx::fiber back;  // the loop, while the fiber runs
  const std::function<void()>* task = nullptr;
  Completion* completion = nullptr;
  std::exception_ptr error;
  bool finished = false;
  std::uint32_t slot = 0;
  // The wait's number, from one counter of the loop's (never reused, not even by the next
  // fiber in this slot), set at the start of every wait and bumped at its end: a timer or an
  // event of an older wait is stale.
  std::uint64_t gen = 0;
  bool waiting = false;
  int wait_fd = -1;        // the descriptor waited for (armed in the epoll set), or -1
  std::uint32_t revents = 0;
  // The stack, for the sanitizer's annotations.
  const void* stack_bottom = nullptr;
  std::size_t stack_size = 0;
#ifdef NXTLOOP_ASAN_FIBERS
  void* fake_stack = nullptr;
#endif
};

struct Timer {
  Clock::time_point at;
  std::uint64_t order;  // equal deadlines: first come, first run
  std::uint32_t slot;
  std::uint64_t gen;
  bool operator>(const Timer& o) const noexcept { return at != o.at ? at > o.at : order > o.order; }
};

// protected_fixedsize_stack, telling the fiber where its stack is.
struct RecordingStack {
  ctx::protected_fixedsize_stack inner;
  Fiber* fiber;
  ctx::stack_context allocate() {
    auto sc = inner.allocate();
    fiber->stack_size = sc.size;
    fiber->stack_bottom = static_cast<const char*>(sc.sp) - sc.size;
    return sc;
  }
  void deallocate(ctx::stack_context& sc) noexcept { inner.deallocate(sc); }
};

constexpr std::uint64_t kEventFdKey = ~std::uint64_t{0};

// How long a wake-up may be put off to take the waits due just after the first with it
// (the kernel's own timer slack, 50 us by default, does the same for one timer).
constexpr Clock::duration kCoalesceWindow = std::chrono::microseconds{250};

}  // namespace

struct FiberLoop::Impl {
  std::size_t stack_bytes;
  int epoll_fd = -1;
  int event_fd = -1;
  std::thread thread;

  // Posted by other threads.
  std::mutex post_mutex;
  std::vector<Fiber*> posted;
  bool stopping = false;

  // The loop's own (its thread only).
  std::vector<std::unique_ptr<Fiber>> slots;
  std::vector<std::uint32_t> free_slots;
  std::vector<Timer> timers;  // a min-heap (std::greater)
  std::uint64_t timer_order = 0;
  std::uint64_t wait_counter = 0;  // Fiber::gen
  bool use_pwait2 = true;
  std::vector<Fiber*> ready, running;
  std::vector<std::size_t> scan;  // the coalescing pass's nodes to visit (kept: no allocation a wake-up)
  std::uint64_t live = 0;
  Fiber* current = nullptr;
  // The loop thread's stack, for the annotations of a switch back to it.
  const void* loop_stack_bottom = nullptr;
  std::size_t loop_stack_size = 0;

  std::atomic<std::uint64_t> wakeups{0}, resumes{0}, fibers{0}, spawned{0}, timer_count{0};
  std::array<std::atomic<std::uint64_t>, kLatenessBucketsMs.size() + 1> timer_lateness{};
  std::atomic<std::uint64_t> timer_lateness_sum_ns{0};

  void main();
  void take_posted();
  void spawn(std::unique_ptr<Fiber> f);
  void resume(Fiber* f);
  void yield(Fiber* f);
  static void complete(Completion* c, std::exception_ptr error);
  void wake(Fiber* f, std::uint32_t revents);
  void add_timer(Fiber* f, Clock::time_point t);
  bool live_timer(const Timer& t) const noexcept;
  void wait_for_events();
};

namespace {
thread_local FiberLoop::Impl* tl_loop = nullptr;
}  // namespace

FiberLoop::FiberLoop(std::string name, std::size_t stack_bytes) : impl_(std::make_unique<Impl>()) {
#ifdef NXTLOOP_ASAN_FIBERS
  stack_bytes *= 4;  // the sanitizer's frames are larger, and its redzones sit on the stack
#endif
  impl_->stack_bytes = stack_bytes;
  impl_->epoll_fd = ::epoll_create1(EPOLL_CLOEXEC);
  if (impl_->epoll_fd < 0) throw std::system_error(errno, std::generic_category(), "epoll_create1");
  impl_->event_fd = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  epoll_event ev{};
  ev.events = EPOLLIN;
  ev.data.u64 = kEventFdKey;
  if (impl_->event_fd < 0 || ::epoll_ctl(impl_->epoll_fd, EPOLL_CTL_ADD, impl_->event_fd, &ev) != 0) {
    const int err = errno;
    if (impl_->event_fd >= 0) ::close(impl_->event_fd);
    ::close(impl_->epoll_fd);
    throw std::system_error(err, std::generic_category(), "eventfd");
  }
  impl_->timers.reserve(256);
  impl_->ready.reserve(256);
  impl_->running.reserve(256);
  impl_->thread = std::thread{[p = impl_.get()] { p->main(); }};
  ::pthread_setname_np(impl_->thread.native_handle(), name.substr(0, 15).c_str());
}

FiberLoop::~FiberLoop() {
  {
    std::lock_guard lock{impl_->post_mutex};
    impl_->stopping = true;
  }
  const std::uint64_t one = 1;
  if (::write(impl_->event_fd, &one, sizeof one) < 0) {}
  if (impl_->thread.joinable()) impl_->thread.join();
  ::close(impl_->event_fd);
  ::close(impl_->epoll_fd);
}

FiberLoop::Stats FiberLoop::stats() const noexcept {
  Stats s{impl_->wakeups.load(std::memory_order_relaxed), impl_->resumes.load(std::memory_order_relaxed),
          impl_->fibers.load(std::memory_order_relaxed), impl_->spawned.load(std::memory_order_relaxed),
          impl_->timer_count.load(std::memory_order_relaxed)};
  for (std::size_t b = 0; b < s.timer_lateness.size(); ++b)
    s.timer_lateness[b] = impl_->timer_lateness[b].load(std::memory_order_relaxed);
  s.timer_lateness_sum_ns = impl_->timer_lateness_sum_ns.load(std::memory_order_relaxed);
  return s;
}

void FiberLoop::run(const std::function<void()>& task) {
  if (tl_loop == impl_.get() && tl_loop->current != nullptr) {
    task();
    return;
  }
  Completion done;
  auto fiber = std::make_unique<Fiber>();
  fiber->task = &task;
  fiber->completion = &done;
  {
    std::lock_guard lock{impl_->post_mutex};
    if (impl_->stopping) throw std::logic_error("FiberLoop::run after the loop began to stop");
    impl_->posted.push_back(fiber.release());
  }
  const std::uint64_t one = 1;
  if (::write(impl_->event_fd, &one, sizeof one) < 0) {}
  std::unique_lock lock{done.mutex};
  done.cv.wait(lock, [&] { return done.done; });
  if (done.error) std::rethrow_exception(done.error);
}

void FiberLoop::Impl::take_posted() {
  std::vector<Fiber*> batch;
  {
    std::lock_guard lock{post_mutex};
    batch.swap(posted);
  }
  for (Fiber* raw : batch) {
    Completion* c = raw->completion;
    try {
      spawn(std::unique_ptr<Fiber>{raw});
    } catch (...) {
      // No memory for its stack or its slot: the caller's run() throws; the loop goes on.
      complete(c, std::current_exception());
    }
  }
}

void FiberLoop::Impl::spawn(std::unique_ptr<Fiber> f) {
  // What may throw (the stack, room in the vectors) comes first; the slot is taken last.
  Fiber* p = f.get();
  p->self = ctx::fiber{std::allocator_arg, RecordingStack{ctx::protected_fixedsize_stack{stack_bytes}, p},
                       [this, p](ctx::fiber&& back) {
#ifdef NXTLOOP_ASAN_FIBERS
                         __sanitizer_finish_switch_fiber(nullptr, &loop_stack_bottom, &loop_stack_size);
#endif
                         p->back = std::move(back);
                         try {
                           (*p->task)();
                         } catch (...) {
                           p->error = std::current_exception();
                         }
                         p->finished = true;
#ifdef NXTLOOP_ASAN_FIBERS
                         // The last switch out: the fiber's fake stack goes with it.
                         __sanitizer_start_switch_fiber(nullptr, loop_stack_bottom, loop_stack_size);
#endif
                         return std::move(p->back);
                       }};
  ready.reserve(ready.size() + 1);
  if (free_slots.empty()) {
    slots.emplace_back();
    free_slots.push_back(static_cast<std::uint32_t>(slots.size() - 1));
  }
  p->slot = free_slots.back();
  free_slots.pop_back();
  slots[p->slot] = std::move(f);
  ++live;
  fibers.store(live, std::memory_order_relaxed);
  spawned.fetch_add(1, std::memory_order_relaxed);
  ready.push_back(p);
}

void FiberLoop::Impl::resume(Fiber* f) {
  current = f;
  resumes.fetch_add(1, std::memory_order_relaxed);
#ifdef NXTLOOP_ASAN_FIBERS
  void* loop_fake = nullptr;
  __sanitizer_start_switch_fiber(&loop_fake, f->stack_bottom, f->stack_size);
#endif
  f->self = std::move(f->self).resume();
#ifdef NXTLOOP_ASAN_FIBERS
  __sanitizer_finish_switch_fiber(loop_fake, nullptr, nullptr);
#endif
  current = nullptr;
  if (!f->finished) return;
  // Its stack is gone with its last switch; tell the thread that waits.
  auto owned = std::move(slots[f->slot]);
  free_slots.push_back(f->slot);
  --live;
  fibers.store(live, std::memory_order_relaxed);
  complete(owned->completion, owned->error);
}

void FiberLoop::Impl::complete(Completion* c, std::exception_ptr error) {
  // Notified under the lock: the caller may return (and its Completion, on its stack, go)
  // as soon as it sees done, which it cannot before the lock is let go.
  std::lock_guard lock{c->mutex};
  c->error = std::move(error);
  c->done = true;
  c->cv.notify_one();
}

void FiberLoop::Impl::yield(Fiber* f) {
#ifdef NXTLOOP_ASAN_FIBERS
  __sanitizer_start_switch_fiber(&f->fake_stack, loop_stack_bottom, loop_stack_size);
#endif
  f->back = std::move(f->back).resume();
#ifdef NXTLOOP_ASAN_FIBERS
  __sanitizer_finish_switch_fiber(f->fake_stack, &loop_stack_bottom, &loop_stack_size);
#endif
}

void FiberLoop::Impl::add_timer(Fiber* f, Clock::time_point t) {
  timers.push_back(Timer{t, timer_order++, f->slot, f->gen});
  std::push_heap(timers.begin(), timers.end(), std::greater<>{});
}

void FiberLoop::Impl::wake(Fiber* f, std::uint32_t revents) {
  f->waiting = false;
  f->gen = ++wait_counter;  // its timer, if any, is stale now
  f->revents = revents;
  ready.push_back(f);
}

bool FiberLoop::Impl::live_timer(const Timer& t) const noexcept {
  return t.slot < slots.size() && slots[t.slot] && slots[t.slot]->waiting && slots[t.slot]->gen == t.gen;
}

void FiberLoop::Impl::wait_for_events() {
  // Descriptor waits that ended by their event leave their timeouts behind until due: when
  // those outnumber the fibers four to one, they go (one pass), so that the heap and the
  // coalescing pass below stay the size of the waits outstanding.
  if (timers.size() > 64 && timers.size() > 4 * live) {
    std::erase_if(timers, [&](const Timer& t) { return !live_timer(t); });
    std::make_heap(timers.begin(), timers.end(), std::greater<>{});
  }
  timer_count.store(timers.size(), std::memory_order_relaxed);
  timespec ts{};
  const timespec* timeout = nullptr;
  Clock::time_point wake_at{};
  bool timed_sleep = false;  // a timeout still ahead: the wake-up's lateness is the timer's
  if (!timers.empty()) {
    // The wake-up is put off (by kCoalesceWindow at most) to the last wait due within the
    // window of the first: the replies of robots that started together come back spread by
    // the time each took to send, tens of microseconds apart, and are taken on one wake-up.
    // Only the heap's nodes due within the window are visited: a node due after it has no
    // descendant due before (the heap's order), so a wake-up reads the waits it takes and
    // their children, not every wait outstanding (at 256 robots this function's own share of
    // nxtloopd's CPU went from 6.0 % to 4.8 %; most of what is left is the one load of each
    // named fiber's `waiting`, a cache miss: bench/README.md).
    wake_at = timers.front().at;
    const auto window_end = wake_at + kCoalesceWindow;
    scan.clear();
    scan.push_back(0);
    while (!scan.empty()) {
      const std::size_t i = scan.back();
      scan.pop_back();
      const Timer& t = timers[i];
      if (t.at > window_end) continue;
      if (t.at > wake_at && live_timer(t)) wake_at = t.at;
      if (2 * i + 1 < timers.size()) scan.push_back(2 * i + 1);
      if (2 * i + 2 < timers.size()) scan.push_back(2 * i + 2);
    }
    const auto left = wake_at - std::chrono::steady_clock::now();
    const auto ns = std::max<std::int64_t>(0, std::chrono::duration_cast<std::chrono::nanoseconds>(left).count());
    ts.tv_sec = static_cast<time_t>(ns / 1'000'000'000);
    ts.tv_nsec = static_cast<long>(ns % 1'000'000'000);
    timeout = &ts;
    timed_sleep = ns > 0;
  }
  epoll_event events[64];
  int n = use_pwait2 ? ::epoll_pwait2(epoll_fd, events, 64, timeout, nullptr) : -1;
  if (n < 0 && (!use_pwait2 || errno == ENOSYS || errno == EPERM)) {
    // A kernel before 5.11, or a sandbox that refuses it: milliseconds, rounded up.
    use_pwait2 = false;
    const int ms = timeout == nullptr ? -1
                                      : static_cast<int>(std::min<long long>(
                                            (static_cast<long long>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec + 999'999) / 1'000'000,
                                            1 << 30));
    n = ::epoll_wait(epoll_fd, events, 64, ms);
  }
  wakeups.fetch_add(1, std::memory_order_relaxed);
  // Not on the epoll_wait fallback: its timeout is rounded up to a millisecond, which would
  // read as lateness.
  if (n == 0 && timed_sleep && use_pwait2) {
    const auto late = std::max<std::int64_t>(0, std::chrono::duration_cast<std::chrono::nanoseconds>(
                                                    std::chrono::steady_clock::now() - wake_at).count());
    timer_lateness[lateness_bucket(static_cast<double>(late) * 1e-6)].fetch_add(1, std::memory_order_relaxed);
    timer_lateness_sum_ns.fetch_add(static_cast<std::uint64_t>(late), std::memory_order_relaxed);
  }
  for (int i = 0; i < n; ++i) {
    const auto key = events[i].data.u64;
    if (key == kEventFdKey) {
      std::uint64_t count = 0;
      if (::read(event_fd, &count, sizeof count) < 0) {}
      continue;
    }
    const auto slot = static_cast<std::uint32_t>(key >> 32), gen = static_cast<std::uint32_t>(key);  // its low half
    if (slot >= slots.size() || !slots[slot]) continue;
    Fiber* f = slots[slot].get();
    if (!f->waiting || static_cast<std::uint32_t>(f->gen) != gen || f->wait_fd < 0) continue;
    f->wait_fd = -1;  // EPOLLONESHOT: disarmed by the event
    wake(f, events[i].events);
  }
  const auto now = std::chrono::steady_clock::now();
  while (!timers.empty() && timers.front().at <= now) {
    const Timer t = timers.front();
    std::pop_heap(timers.begin(), timers.end(), std::greater<>{});
    timers.pop_back();
    if (!live_timer(t)) continue;
    Fiber* f = slots[t.slot].get();
    if (f->wait_fd >= 0) {
      ::epoll_ctl(epoll_fd, EPOLL_CTL_DEL, f->wait_fd, nullptr);
      f->wait_fd = -1;
    }
    wake(f, 0);
  }
}

void FiberLoop::Impl::main() {
  tl_loop = this;
  for (;;) {
    take_posted();
    while (!ready.empty()) {
      running.swap(ready);
      for (Fiber* f : running) resume(f);
      running.clear();
      take_posted();
    }
    {
      std::lock_guard lock{post_mutex};
      if (stopping && live == 0 && posted.empty()) break;
    }
    wait_for_events();
  }
  tl_loop = nullptr;
}

bool on_fiber() noexcept { return tl_loop != nullptr && tl_loop->current != nullptr; }

bool fiber_sleep_until(Clock::time_point t) {
  if (!on_fiber()) return false;
  auto* loop = tl_loop;
  Fiber* f = loop->current;
  // Woken only by its own timer; the loop is checked all the same: never before t.
  while (t > std::chrono::steady_clock::now()) {
    f->gen = ++loop->wait_counter;
    f->waiting = true;
    loop->add_timer(f, t);
    loop->yield(f);
  }
  return true;
}

int poll_one(pollfd& p, int timeout_ms) {
  if (!on_fiber() || timeout_ms == 0) return ::poll(&p, 1, timeout_ms);
  auto* loop = tl_loop;
  Fiber* f = loop->current;
  f->gen = ++loop->wait_counter;
  epoll_event ev{};
  ev.events = EPOLLONESHOT | ((p.events & POLLIN) ? EPOLLIN : 0u) | ((p.events & POLLOUT) ? EPOLLOUT : 0u) |
              ((p.events & POLLPRI) ? EPOLLPRI : 0u);
  ev.data.u64 = (std::uint64_t{f->slot} << 32) | static_cast<std::uint32_t>(f->gen);
  // Armed again if the descriptor is in the set from an earlier wait; added otherwise.
  if (::epoll_ctl(loop->epoll_fd, EPOLL_CTL_MOD, p.fd, &ev) != 0) {
    if (errno != ENOENT || ::epoll_ctl(loop->epoll_fd, EPOLL_CTL_ADD, p.fd, &ev) != 0) return ::poll(&p, 1, timeout_ms);
  }
  f->wait_fd = p.fd;
  f->waiting = true;
  if (timeout_ms > 0) loop->add_timer(f, std::chrono::steady_clock::now() + std::chrono::milliseconds{timeout_ms});
  loop->yield(f);
  p.revents = 0;
  if (f->revents & EPOLLIN) p.revents |= POLLIN;
  if (f->revents & EPOLLOUT) p.revents |= POLLOUT;
  if (f->revents & EPOLLPRI) p.revents |= POLLPRI;
  if (f->revents & EPOLLERR) p.revents |= POLLERR;
  if (f->revents & EPOLLHUP) p.revents |= POLLHUP;
  return p.revents != 0 ? 1 : 0;
}

}  // namespace nxtloop::protocol
