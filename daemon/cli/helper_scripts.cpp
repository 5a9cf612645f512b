// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/cli/helper_scripts.hpp"

#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include <cstdlib>

extern char** environ;

namespace nxtloop::daemon {
namespace {
bool exists(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0;
}
}  // namespace

std::string scripts_dir() {
  if (const char* env = std::getenv("NXTLOOP_SCRIPTS")) return env;
  if (exists(NXTLOOP_INSTALLED_SCRIPTS "/plot_run.py")) return NXTLOOP_INSTALLED_SCRIPTS;
  return NXTLOOP_SOURCE_SCRIPTS;
}

std::string python() {
  if (const char* env = std::getenv("NXTLOOP_PYTHON")) return env;
  return exists("/usr/bin/python3") ? "/usr/bin/python3" : "python3";
}

int run_script(const std::string& name, const std::vector<std::string>& args) {
  std::vector<std::string> argv{python(), scripts_dir() + "/" + name};
  argv.insert(argv.end(), args.begin(), args.end());
  std::vector<char*> c;
  for (auto& a : argv) c.push_back(a.data());
  c.push_back(nullptr);
  pid_t pid = -1;
  if (::posix_spawnp(&pid, c[0], nullptr, nullptr, c.data(), environ) != 0) return -1;
  int status = 0;
  if (::waitpid(pid, &status, 0) != pid) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace nxtloop::daemon
