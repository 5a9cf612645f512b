// SPDX-License-Identifier: GPL-3.0-or-later
#include "tests/support/headless_chromium.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <thread>
#include <vector>

extern char** environ;

namespace nxtloop::testing {

bool HeadlessChromium::installed() { return ::access(kPath, X_OK) == 0; }

HeadlessChromium::HeadlessChromium(const std::string& profile_dir) {
  int commands[2];  // the browser reads [0] as its fd 3
  int answers[2];   // the browser writes [1] as its fd 4
  if (::pipe2(commands, O_CLOEXEC) != 0) return;
  if (::pipe2(answers, O_CLOEXEC) != 0) {
    ::close(commands[0]);
    ::close(commands[1]);
    return;
  }
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, commands[0], 3);
  posix_spawn_file_actions_adddup2(&actions, answers[1], 4);
  // Chromium's own chatter (D-Bus absent in a container) is not the test's output.
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, "/dev/null", O_WRONLY, 0);
  const std::vector<std::string> argv{kPath,
                                      "--headless",
                                      "--no-sandbox",
                                      "--disable-gpu",
                                      "--disable-background-networking",
                                      "--disable-component-update",
                                      "--disable-sync",
                                      "--no-first-run",
                                      "--disable-quic",
                                      "--remote-debugging-pipe",
                                      "--user-data-dir=" + profile_dir,
                                      "about:blank"};
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  if (::posix_spawn(&pid_, kPath, &actions, nullptr, args.data(), environ) != 0) {
    pid_ = -1;
    error_ = "cannot start chromium";
  }
  posix_spawn_file_actions_destroy(&actions);
  ::close(commands[0]);
  ::close(answers[1]);
  to_browser_ = commands[1];
  from_browser_ = answers[0];
  ::signal(SIGPIPE, SIG_IGN);
}

HeadlessChromium::~HeadlessChromium() {
  if (pid_ > 0) close(std::chrono::milliseconds{3000});
  if (to_browser_ >= 0) ::close(to_browser_);
  if (from_browser_ >= 0) ::close(from_browser_);
}

bool HeadlessChromium::send(const nlohmann::json& message) {
  std::string text = message.dump();
  text.push_back('\0');
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(to_browser_, text.data() + done, text.size() - done);
    if (n <= 0) {
      error_ = "the browser's command pipe closed";
      return false;
    }
    done += static_cast<std::size_t>(n);
  }
  return true;
}

std::optional<nlohmann::json> HeadlessChromium::next_message(std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    if (const auto end = buffer_.find('\0'); end != std::string::npos) {
      auto message = nlohmann::json::parse(buffer_.substr(0, end), nullptr, false);
      buffer_.erase(0, end + 1);
      if (!message.is_discarded()) return message;
      continue;
    }
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) return std::nullopt;
    pollfd p{from_browser_, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(left.count())) <= 0) continue;
    char chunk[16384];
    const ssize_t n = ::read(from_browser_, chunk, sizeof chunk);
    if (n <= 0) {
      error_ = "the browser closed its answer pipe";
      return std::nullopt;
    }
    buffer_.append(chunk, static_cast<std::size_t>(n));
  }
}

void HeadlessChromium::poll_events(std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (!next_message(left)) return;  // events are not needed; they are read so the pipe never fills
  }
}

std::optional<nlohmann::json> HeadlessChromium::call(const std::string& method, const nlohmann::json& params,
                                                     const std::string& session, std::chrono::milliseconds timeout) {
  if (pid_ <= 0) return std::nullopt;
  const int id = next_id_++;
  nlohmann::json message{{"id", id}, {"method", method}, {"params", params}};
  if (!session.empty()) message["sessionId"] = session;
  if (!send(message)) return std::nullopt;
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    auto answer = next_message(left);
    if (!answer) break;
    if (!answer->contains("id") || (*answer)["id"] != id) continue;  // an event, or another answer
    if (answer->contains("error")) {
      error_ = method + ": " + (*answer)["error"].dump();
      return std::nullopt;
    }
    return (*answer)["result"];
  }
  if (error_.empty()) error_ = method + ": no answer";
  return std::nullopt;
}

std::optional<std::string> HeadlessChromium::open(const std::string& url, std::chrono::milliseconds timeout) {
  auto target = call("Target.createTarget", {{"url", url}}, "", timeout);
  if (!target || !target->contains("targetId")) return std::nullopt;
  auto attached = call("Target.attachToTarget", {{"targetId", (*target)["targetId"]}, {"flatten", true}}, "", timeout);
  if (!attached || !attached->contains("sessionId")) return std::nullopt;
  return (*attached)["sessionId"].get<std::string>();
}

std::optional<nlohmann::json> HeadlessChromium::evaluate(const std::string& session, const std::string& expression,
                                                         std::chrono::milliseconds timeout) {
  auto result = call("Runtime.evaluate", {{"expression", expression}, {"returnByValue", true}, {"awaitPromise", true}},
                     session, timeout);
  if (!result || result->contains("exceptionDetails")) return std::nullopt;
  return (*result)["result"].value("value", nlohmann::json{});
}

int HeadlessChromium::close(std::chrono::milliseconds grace) {
  if (pid_ <= 0) return -1;
  if (to_browser_ >= 0) send({{"id", next_id_++}, {"method", "Browser.close"}, {"params", nlohmann::json::object()}});
  const auto deadline = std::chrono::steady_clock::now() + grace;
  int status = 0;
  while (std::chrono::steady_clock::now() < deadline) {
    if (::waitpid(pid_, &status, WNOHANG) == pid_) {
      pid_ = -1;
      return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    }
    poll_events(std::chrono::milliseconds{20});
  }
  ::kill(pid_, SIGKILL);
  ::waitpid(pid_, &status, 0);
  pid_ = -1;
  return -1;
}

}  // namespace nxtloop::testing
