// SPDX-License-Identifier: GPL-3.0-or-later
// Named spdlog loggers, one per module ("protocol.client", "sim.server", ...), all on one
// stderr sink, all at the level the program's --log-level chose.
#pragma once

#include <spdlog/spdlog.h>

#include <memory>
#include <optional>
#include <string_view>

namespace nxtloop::logging {

std::shared_ptr<spdlog::logger> get(std::string_view name);

// Applies to every logger, those made later included.
void set_level(spdlog::level::level_enum level);

// "trace", "debug", "info", "warn", "error", "off"; nullopt for anything else.
std::optional<spdlog::level::level_enum> parse_level(std::string_view text);

}  // namespace nxtloop::logging
