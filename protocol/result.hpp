// SPDX-License-Identifier: GPL-3.0-or-later
// Result<T, E>: the project's one error convention, an expected-style value the caller must
// look at. C++20 has no std::expected, and this is all of it the project needs.
#pragma once

#include <cstdlib>
#include <optional>
#include <type_traits>
#include <utility>
#include <variant>

#include "protocol/error.hpp"

namespace nxtloop {

template <class T, class E = protocol::Error>
class [[nodiscard]] Result {
  static_assert(!std::is_same_v<T, E>, "value and error types must differ");

 public:
  // Implicit on purpose: `return value;` and `return error;` both read naturally.
  Result(T value) : v_(std::in_place_index<0>, std::move(value)) {}  // NOLINT
  Result(E error) : v_(std::in_place_index<1>, std::move(error)) {}  // NOLINT

  bool ok() const noexcept { return v_.index() == 0; }
  explicit operator bool() const noexcept { return ok(); }

  T& value() & { return *std::get_if<0>(&checked()); }
  const T& value() const& { return *std::get_if<0>(&checked()); }
  T&& value() && { return std::move(*std::get_if<0>(&checked())); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }

  const E& error() const {
    if (ok()) [[unlikely]] std::abort();
    return *std::get_if<1>(&v_);
  }

 private:
  // Reading the value of an error is a bug in the caller: stop there, in every build.
  std::variant<T, E>& checked() {
    if (!ok()) [[unlikely]] std::abort();
    return v_;
  }
  const std::variant<T, E>& checked() const {
    if (!ok()) [[unlikely]] std::abort();
    return v_;
  }
  std::variant<T, E> v_;
};

template <class E>
class [[nodiscard]] Result<void, E> {
 public:
  Result() = default;
  Result(E error) : e_(std::move(error)) {}  // NOLINT

  bool ok() const noexcept { return !e_.has_value(); }
  explicit operator bool() const noexcept { return ok(); }
  const E& error() const {
    if (ok()) [[unlikely]] std::abort();
    return *e_;
  }

 private:
  std::optional<E> e_;
};

}  // namespace nxtloop
