// SPDX-License-Identifier: GPL-3.0-or-later
// A program the test starts, with its standard output on a pipe; it is ended by its PID
// (SIGTERM, then SIGKILL after a bound) when the test is done with it.
#pragma once

#include <sys/types.h>

#include <chrono>
#include <optional>
#include <string>
#include <vector>

namespace nxtloop::testing {

class ChildProcess {
 public:
  explicit ChildProcess(const std::vector<std::string>& argv);
  ~ChildProcess();
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  bool started() const { return pid_ > 0; }
  pid_t pid() const { return pid_; }
  // The next line of standard output, or nullopt at end or after the timeout.
  std::optional<std::string> read_line(std::chrono::milliseconds timeout);
  // SIGTERM, then the exit status (or -1 if it had to be killed).
  int terminate(std::chrono::milliseconds grace = std::chrono::milliseconds{5000});
  // Waits for it to exit by itself; -1 on timeout (then it is killed).
  int wait(std::chrono::milliseconds timeout);

 private:
  pid_t pid_ = -1;
  int out_ = -1;
  std::string buffer_;
};

}  // namespace nxtloop::testing
