// SPDX-License-Identifier: GPL-3.0-or-later
// Replaces the global operator new of the test binary that includes it (include it in one
// source file only) to count the allocations made on the current thread while counting is
// on. The operators pair malloc and free on purpose.
#pragma once

#include <cstdlib>
#include <new>

namespace nxtloop::testing {
inline thread_local bool t_counting_allocations = false;
inline thread_local long t_allocations = 0;

// Counts the allocations made on this thread by f.
template <class F>
long allocations_in(F&& f) {
  t_allocations = 0;
  t_counting_allocations = true;
  f();
  t_counting_allocations = false;
  return t_allocations;
}
}  // namespace nxtloop::testing

void* operator new(std::size_t size) {
  if (nxtloop::testing::t_counting_allocations) ++nxtloop::testing::t_allocations;
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc{};
}
void* operator new[](std::size_t size) { return operator new(size); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
