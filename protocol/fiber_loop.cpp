// SPDX-License-Identifier: GPL-3.0-or-later
#include "protocol/fiber_loop.hpp"

#include <boost/context/fiber.hpp>
#include <boost/context/stack_context.hpp>

#include <pthread.h>
#include <signal.h>
#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <exception>
#include <mutex>
#include <new>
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
  // The stack's usable part, for the sanitizer's annotations.
  const void* stack_bottom = nullptr;
  std::size_t stack_size = 0;
  std::string name;  // for the guard registry's line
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

// ---- The guard registry: the live fibers' guard ranges, read by the fault handler ----
//
// Entries in chunks that are never freed (a chunk is added when every entry is taken), each
// claimed with a compare-exchange and published by its state: the handler reads them with
// atomic loads only (async-signal-safe), while other loops' threads add and drop theirs.

constexpr std::size_t kGuardBytes = 64 * 1024;
constexpr std::size_t kNameBytes = 48;

struct GuardEntry {
  enum : std::uint32_t { kFree = 0, kWriting = 1, kLive = 2 };
  std::atomic<std::uint32_t> state{kFree};
  std::atomic<std::uintptr_t> lo{0}, hi{0};  // the guard: [lo, hi)
  std::atomic<std::uint64_t> usable_kib{0};
  std::array<std::atomic<char>, kNameBytes> name{};  // NUL-terminated
};
static_assert(std::atomic<std::uintptr_t>::is_always_lock_free && std::atomic<std::uint32_t>::is_always_lock_free &&
              std::atomic<char>::is_always_lock_free);

struct GuardChunk {
  std::array<GuardEntry, 128> entries;
  std::atomic<GuardChunk*> next{nullptr};
};

GuardChunk g_guards;  // the first chunk; the others are new'd and kept for the process's life

GuardEntry* register_guard(std::uintptr_t lo, std::uintptr_t hi, std::size_t usable, std::string_view name) {
  for (GuardChunk* c = &g_guards;;) {
    for (auto& e : c->entries) {
      std::uint32_t expected = GuardEntry::kFree;
      if (!e.state.compare_exchange_strong(expected, GuardEntry::kWriting, std::memory_order_acquire)) continue;
      e.lo.store(lo, std::memory_order_relaxed);
      e.hi.store(hi, std::memory_order_relaxed);
      e.usable_kib.store(usable / 1024, std::memory_order_relaxed);
      const std::size_t n = std::min(name.size(), kNameBytes - 1);
      for (std::size_t i = 0; i < n; ++i) e.name[i].store(name[i], std::memory_order_relaxed);
      e.name[n].store('\0', std::memory_order_relaxed);
      e.state.store(GuardEntry::kLive, std::memory_order_release);
      return &e;
    }
    GuardChunk* next = c->next.load(std::memory_order_acquire);
    if (next == nullptr) {
      auto fresh = std::make_unique<GuardChunk>();
      if (c->next.compare_exchange_strong(next, fresh.get(), std::memory_order_acq_rel)) {
        next = fresh.release();
      }  // else another thread added one: next is it, and ours goes
    }
    c = next;
  }
}

void unregister_guard(GuardEntry* e) noexcept {
  if (e != nullptr) e->state.store(GuardEntry::kFree, std::memory_order_release);
}

// The live entry whose guard holds `addr`, or null; its name and size copied out (the entry
// is checked again after the copy: another thread may have reused it meanwhile).
const GuardEntry* find_guard(std::uintptr_t addr, char (&name)[kNameBytes], std::uint64_t& usable_kib) noexcept {
  for (const GuardChunk* c = &g_guards; c != nullptr; c = c->next.load(std::memory_order_acquire)) {
    for (const auto& e : c->entries) {
      if (e.state.load(std::memory_order_acquire) != GuardEntry::kLive) continue;
      const auto lo = e.lo.load(std::memory_order_relaxed), hi = e.hi.load(std::memory_order_relaxed);
      if (addr < lo || addr >= hi) continue;
      for (std::size_t i = 0; i < kNameBytes; ++i) name[i] = e.name[i].load(std::memory_order_relaxed);
      name[kNameBytes - 1] = '\0';
      usable_kib = e.usable_kib.load(std::memory_order_relaxed);
      std::atomic_thread_fence(std::memory_order_acquire);
      if (e.state.load(std::memory_order_relaxed) == GuardEntry::kLive && e.lo.load(std::memory_order_relaxed) == lo) {
        return &e;
      }
    }
  }
  return nullptr;
}

// ---- The fault handler ----

struct sigaction g_previous_segv {}, g_previous_bus {};

// Appends to a fixed buffer (no allocation, no locale: async-signal-safe).
struct LineBuffer {
  char text[256];
  std::size_t n = 0;
  void put(const char* s) noexcept {
    while (*s != '\0' && n < sizeof text) text[n++] = *s++;
  }
  void put_unsigned(std::uint64_t v, unsigned base) noexcept {
    char digits[24];
    std::size_t k = 0;
    do {
      digits[k++] = "0123456789abcdef"[v % base];
      v /= base;
    } while (v != 0);
    while (k > 0 && n < sizeof text) text[n++] = digits[--k];
  }
};

void write_all(const char* p, std::size_t n) noexcept {
  while (n > 0) {
    const ssize_t w = ::write(STDERR_FILENO, p, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return;
    p += w;
    n -= static_cast<std::size_t>(w);
  }
}

void on_fault(int sig, siginfo_t* info, void* uctx) {
  const int saved_errno = errno;
  const struct sigaction& previous = sig == SIGBUS ? g_previous_bus : g_previous_segv;
  // A fault the kernel raised (si_code > 0), not a signal some process sent.
  const bool fault = info != nullptr && info->si_code > 0;
  if (fault) {
    char name[kNameBytes];
    std::uint64_t kib = 0;
    const auto addr = reinterpret_cast<std::uintptr_t>(info->si_addr);
    if (find_guard(addr, name, kib) != nullptr) {
      LineBuffer line;
      line.put("nxtloop: fiber '");
      line.put(name);
      line.put("' overflowed its ");
      line.put_unsigned(kib, 10);
      line.put(" KiB stack (fault at 0x");
      line.put_unsigned(addr, 16);
      line.put("): the process stops\n");
      write_all(line.text, line.n);
      // The handling there was before takes the fault again as the instruction runs again
      // (the default: a core, the process killed by the signal).
      ::sigaction(sig, &previous, nullptr);
      errno = saved_errno;
      return;
    }
  }
  // Anything else: to the previous handling, unchanged.
  if ((previous.sa_flags & SA_SIGINFO) != 0) {
    if (previous.sa_sigaction != nullptr) previous.sa_sigaction(sig, info, uctx);
  } else if (previous.sa_handler == SIG_IGN && !fault) {
    // ignored, as it was
  } else if (previous.sa_handler == SIG_DFL || previous.sa_handler == SIG_IGN) {
    // (A fault cannot be ignored: the kernel would have killed the process.) The default
    // again, and the signal again: a fault by its instruction running again, a sent signal
    // by raise (pending until this handler returns).
    struct sigaction dfl {};
    dfl.sa_handler = SIG_DFL;
    sigemptyset(&dfl.sa_mask);
    ::sigaction(sig, &dfl, nullptr);
    if (!fault) ::raise(sig);
  } else {
    previous.sa_handler(sig);
  }
  errno = saved_errno;
}

void install_fault_handler() {
  static const bool installed = [] {
    struct sigaction sa {};
    sa.sa_sigaction = on_fault;
    sa.sa_flags = SA_SIGINFO | SA_ONSTACK;
    sigemptyset(&sa.sa_mask);
    // The previous actions are read before ours goes in: the handler never sees them unset.
    ::sigaction(SIGSEGV, nullptr, &g_previous_segv);
    ::sigaction(SIGBUS, nullptr, &g_previous_bus);
    ::sigaction(SIGSEGV, &sa, nullptr);
    ::sigaction(SIGBUS, &sa, nullptr);
    return true;
  }();
  (void)installed;
}

// The loop thread's alternate signal stack (the fault handler cannot run on the fiber's
// stack that overflowed). A thread that already has one keeps it (AddressSanitizer sets its
// own on every thread, and frees what it finds there when the thread ends).
class AltStack {
 public:
  AltStack() {
    stack_t current{};
    if (::sigaltstack(nullptr, &current) == 0 && (current.ss_flags & SS_DISABLE) == 0) return;
    const std::size_t page = static_cast<std::size_t>(::sysconf(_SC_PAGESIZE));
    bytes_ = 64 * 1024;
    void* p = ::mmap(nullptr, bytes_ + page, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS | MAP_STACK, -1, 0);
    if (p == MAP_FAILED) return;  // no alternate stack: an overflow dies by SIGSEGV, unexplained
    ::mprotect(p, page, PROT_NONE);
    stack_t ss{};
    ss.ss_sp = static_cast<char*>(p) + page;
    ss.ss_size = bytes_;
    if (::sigaltstack(&ss, nullptr) != 0) {
      ::munmap(p, bytes_ + page);
      return;
    }
    map_ = p;
    page_ = page;
  }
  ~AltStack() {
    if (map_ == nullptr) return;
    stack_t off{};
    off.ss_flags = SS_DISABLE;
    ::sigaltstack(&off, nullptr);
    ::munmap(map_, bytes_ + page_);
  }
  AltStack(const AltStack&) = delete;
  AltStack& operator=(const AltStack&) = delete;

 private:
  void* map_ = nullptr;
  std::size_t bytes_ = 0, page_ = 0;
};

// ---- The stacks ----

// The deepest the stack [bottom, top) was used, bytes from its top: the lowest page the
// kernel has mapped (a page is mapped when first touched), and in it the lowest byte that
// is not zero (the mapping was all zeros). Not instrumented: the sanitizer may still hold
// redzones of the fiber's last frames as poisoned.
#ifdef NXTLOOP_ASAN_FIBERS
__attribute__((no_sanitize_address))
#endif
std::size_t stack_depth(const char* bottom, const char* top, std::size_t page) noexcept {
  const std::size_t pages = static_cast<std::size_t>(top - bottom) / page;
  unsigned char resident[64];
  for (std::size_t first = 0; first < pages; first += sizeof resident) {
    const std::size_t n = std::min(sizeof resident, pages - first);
    if (::mincore(const_cast<char*>(bottom + first * page), n * page, resident) != 0) return 0;
    for (std::size_t i = 0; i < n; ++i) {
      if ((resident[i] & 1) == 0) continue;
      const char* lowest = bottom + (first + i) * page;
      const auto* word = reinterpret_cast<const volatile std::uint64_t*>(lowest);
      const auto* end = reinterpret_cast<const volatile std::uint64_t*>(lowest + page);
      while (word < end && *word == 0) ++word;
      // A page all zeros (read only, or zeros written): the page's start, an upper bound.
      const char* deepest = word < end ? reinterpret_cast<const char*>(const_cast<const std::uint64_t*>(word)) : lowest;
      return static_cast<std::size_t>(top - deepest);
    }
  }
  return 0;
}

// A fiber's stack: `usable` bytes (rounded up to pages) above kGuardBytes of PROT_NONE, in
// one private anonymous mapping (committed only as touched), its guard in the registry
// while it lives; at its end, how deep it went goes to the loop's high-water mark. In place
// of Boost's protected_fixedsize_stack, whose guard is right (the mapping's lowest page,
// below the lowest usable byte) but one page, which a frame larger than 4 KiB can step
// over (the project is not built with -fstack-clash-protection, GCC 12's default is off),
// and whose mprotect is checked only by an assert that NDEBUG removes. The stack_context is
// Boost's own convention: sp the top, size the whole mapping.
struct GuardedStack {
  std::size_t usable;
  Fiber* fiber;
  std::atomic<std::uint64_t>* high_water;
  GuardEntry* entry = nullptr;

  ctx::stack_context allocate() {
    const std::size_t page = static_cast<std::size_t>(::sysconf(_SC_PAGESIZE));
    const std::size_t size = (usable + page - 1) / page * page;
    const std::size_t guard = (kGuardBytes + page - 1) / page * page;
    void* base = ::mmap(nullptr, guard + size, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS | MAP_STACK, -1, 0);
    if (base == MAP_FAILED) throw std::bad_alloc{};
    // The guard at the mapping's low end, below the lowest usable byte (stacks grow down).
    if (::mprotect(base, guard, PROT_NONE) != 0) {
      const int err = errno;
      ::munmap(base, guard + size);
      throw std::system_error(err, std::generic_category(), "mprotect of a fiber's stack guard");
    }
#ifdef MADV_NOHUGEPAGE
    ::madvise(static_cast<char*>(base) + guard, size, MADV_NOHUGEPAGE);  // touched pages only, 4 KiB each
#endif
    char* const bottom = static_cast<char*>(base) + guard;
    try {
      entry = register_guard(reinterpret_cast<std::uintptr_t>(base), reinterpret_cast<std::uintptr_t>(bottom), size,
                             fiber->name);
    } catch (...) {
      ::munmap(base, guard + size);
      throw;
    }
    fiber->stack_bottom = bottom;
    fiber->stack_size = size;
    ctx::stack_context sc;
    sc.size = guard + size;  // the whole mapping, as deallocate reads it
    sc.sp = bottom + size;   // the top: the stack grows down from it
    return sc;
  }

  void deallocate(ctx::stack_context& sc) noexcept {
    const std::size_t page = static_cast<std::size_t>(::sysconf(_SC_PAGESIZE));
    char* const top = static_cast<char*>(sc.sp);
    char* const base = top - sc.size;
    const std::size_t guard = (kGuardBytes + page - 1) / page * page;
    const std::uint64_t depth = stack_depth(base + guard, top, page);
    std::uint64_t seen = high_water->load(std::memory_order_relaxed);
    while (depth > seen && !high_water->compare_exchange_weak(seen, depth, std::memory_order_relaxed)) {
    }
    unregister_guard(entry);
    entry = nullptr;
    ::munmap(base, sc.size);
  }
};

constexpr std::uint64_t kEventFdKey = ~std::uint64_t{0};

// How long a wake-up may be put off to take the waits due just after the first with it
// (the kernel's own timer slack, 50 us by default, does the same for one timer).
constexpr Clock::duration kCoalesceWindow = std::chrono::microseconds{250};

}  // namespace

struct FiberLoop::Impl {
  std::string name;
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
  std::atomic<std::uint64_t> stack_high_water{0};
  std::atomic<std::uint64_t> fiber_numbers{0};  // for the fibers' default names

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
  const std::size_t page = static_cast<std::size_t>(::sysconf(_SC_PAGESIZE));
  impl_->stack_bytes = (std::max<std::size_t>(stack_bytes, page) + page - 1) / page * page;
  impl_->name = name.substr(0, 15);
  // Under AddressSanitizer too: its own handler is the previous one and gets every fault
  // (a fiber's overflow after the line: its report, then its exit).
  install_fault_handler();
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
  ::pthread_setname_np(impl_->thread.native_handle(), impl_->name.c_str());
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
  s.stack_bytes = impl_->stack_bytes;
  s.stack_high_water = impl_->stack_high_water.load(std::memory_order_relaxed);
  return s;
}

void FiberLoop::run(const std::function<void()>& task, std::string_view fiber_name) {
  if (tl_loop == impl_.get() && tl_loop->current != nullptr) {
    task();
    return;
  }
  Completion done;
  auto fiber = std::make_unique<Fiber>();
  fiber->task = &task;
  fiber->completion = &done;
  fiber->name = fiber_name.empty() ? impl_->name + "#" + std::to_string(impl_->fiber_numbers.fetch_add(1) + 1)
                                   : std::string{fiber_name.substr(0, kNameBytes - 1)};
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
  p->self = ctx::fiber{std::allocator_arg, GuardedStack{stack_bytes, p, &stack_high_water},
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
  const AltStack alt_stack;  // for the fault handler, while the loop runs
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
