// SPDX-License-Identifier: GPL-3.0-or-later
// Debian's chromium, headless, driven over the DevTools protocol on a pipe
// (--remote-debugging-pipe: the browser reads NUL-terminated JSON commands on fd 3 and writes
// its answers and events on fd 4). Tests wait for what a page shows on the real clock, not
// on Chromium's virtual one (--virtual-time-budget runs timers ahead of the network).
#pragma once

#include <sys/types.h>

#include <chrono>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

namespace nxtloop::testing {

class HeadlessChromium {
 public:
  static constexpr const char* kPath = "/usr/bin/chromium";
  static bool installed();

  explicit HeadlessChromium(const std::string& profile_dir);
  ~HeadlessChromium();
  HeadlessChromium(const HeadlessChromium&) = delete;
  HeadlessChromium& operator=(const HeadlessChromium&) = delete;

  bool started() const { return pid_ > 0; }
  // A new tab on `url`; returns its session, or nullopt (error() says why).
  std::optional<std::string> open(const std::string& url, std::chrono::milliseconds timeout);
  // Evaluates a JavaScript expression in the tab (a promise: its result); its JSON value (by
  // value), or nullopt.
  std::optional<nlohmann::json> evaluate(const std::string& session, const std::string& expression,
                                         std::chrono::milliseconds timeout);
  // Evaluates `expression` every 100 ms until `done(value)` or the timeout; the last value.
  template <typename Done>
  nlohmann::json wait_for(const std::string& session, const std::string& expression, Done done,
                          std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    nlohmann::json last;
    while (std::chrono::steady_clock::now() < deadline) {
      if (auto v = evaluate(session, expression, std::chrono::milliseconds{5000})) {
        last = *v;
        if (done(last)) return last;
      }
      poll_events(std::chrono::milliseconds{100});
    }
    return last;
  }
  const std::string& error() const { return error_; }
  // Browser.close, then waits; the exit status (-1 if it had to be killed).
  int close(std::chrono::milliseconds grace = std::chrono::milliseconds{10000});

 private:
  std::optional<nlohmann::json> call(const std::string& method, const nlohmann::json& params,
                                     const std::string& session, std::chrono::milliseconds timeout);
  bool send(const nlohmann::json& message);
  // Reads what the browser wrote for at most `timeout`; one message, or nullopt.
  std::optional<nlohmann::json> next_message(std::chrono::milliseconds timeout);
  void poll_events(std::chrono::milliseconds timeout);

  pid_t pid_ = -1;
  int to_browser_ = -1;
  int from_browser_ = -1;
  int next_id_ = 1;
  std::string buffer_;
  std::string error_;
};

}  // namespace nxtloop::testing
