// SPDX-License-Identifier: GPL-3.0-or-later
#include "protocol/logging.hpp"

#include <spdlog/sinks/stdout_sinks.h>

#include <mutex>
#include <string>

namespace nxtloop::logging {
namespace {
std::mutex g_mutex;
spdlog::level::level_enum g_level = spdlog::level::warn;
spdlog::sink_ptr sink() {
  static auto s = std::make_shared<spdlog::sinks::stderr_sink_mt>();
  return s;
}
}  // namespace

std::shared_ptr<spdlog::logger> get(std::string_view name) {
  std::lock_guard lock{g_mutex};
  const std::string n{name};
  if (auto existing = spdlog::get(n)) return existing;
  auto logger = std::make_shared<spdlog::logger>(n, sink());
  logger->set_level(g_level);
  logger->set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ [%n] %v");
  spdlog::register_logger(logger);
  return logger;
}

void set_level(spdlog::level::level_enum level) {
  std::lock_guard lock{g_mutex};
  g_level = level;
  spdlog::apply_all([level](const std::shared_ptr<spdlog::logger>& l) { l->set_level(level); });
}

std::optional<spdlog::level::level_enum> parse_level(std::string_view text) {
  for (auto level : {spdlog::level::trace, spdlog::level::debug, spdlog::level::info,
                     spdlog::level::warn, spdlog::level::err, spdlog::level::critical,
                     spdlog::level::off}) {
    if (text == spdlog::level::to_string_view(level)) return level;
  }
  if (text == "error") return spdlog::level::err;
  if (text == "warn" || text == "warning") return spdlog::level::warn;
  return std::nullopt;
}

}  // namespace nxtloop::logging
