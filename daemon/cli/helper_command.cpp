// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/cli/helper_command.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include "daemon/loop/brick_connection.hpp"
#include "protocol/brick_client.hpp"
#include "protocol/helper_client.hpp"

namespace nxtloop::daemon {

int run_helper(const HelperOptions& o, std::FILE* out, std::FILE* err) {
  auto spec = protocol::parse_brick_spec(o.brick);
  if (!spec) {
    fmt::print(err, "nxtloop helper: --brick: {}\n", spec.error());
    return 2;
  }
  if (o.action != "install" && o.action != "status" && o.action != "remove") {
    fmt::print(err, "nxtloop helper: expected install, status or remove, not '{}'\n", o.action);
    return 2;
  }
  std::vector<std::uint8_t> rxe;
  if (o.action == "install" || o.action == "status") {
    auto file = protocol::load_helper_file(o.helper_file);
    if (file) {
      rxe = std::move(*file);
    } else if (o.action == "install") {
      fmt::print(err, "nxtloop helper: {}\n", file.error());
      return 2;
    }
  }
  const std::string brick = protocol::to_string(*spec);
  auto fail = [&](const protocol::Error& e) {
    fmt::print(err, "nxtloop helper: brick {}: {}\n", brick, e.message());
    return 1;
  };
  protocol::SteadyClock clock;
  auto connection = connect_brick(*spec, clock);
  if (!connection) return fail(connection.error());
  protocol::BrickClient client{connection->link(), protocol::ClientOptions{o.timeout, &clock}};
  protocol::HelperClient helper{client, clock};

  if (o.action == "status") {
    auto files = helper.inspect();
    if (!files) return fail(files.error());
    fmt::print(out, "brick        {}\n", connection->link().name());
    fmt::print(out, "helper       {}\n",
               files->present ? fmt::format("{} ({} bytes){}", protocol::helper::kFileName, files->size,
                                            rxe.empty()                  ? std::string{}
                                            : rxe.size() == files->size ? ", the same size as this nxtloop's"
                                                                         : fmt::format(", not this nxtloop's ({} bytes): "
                                                                                       "install replaces it",
                                                                                       rxe.size()))
                              : std::string{"not installed"});
    for (const auto& s : files->stale) fmt::print(out, "stale        {} (install or remove deletes it)\n", s);
    fmt::print(out, "running      {}\n", files->running.empty() ? "no program" : files->running);
    fmt::print(out, "free flash   {} bytes\n", files->free_flash);
    return 0;
  }
  if (o.action == "remove") {
    auto removed = helper.remove();
    if (!removed) return fail(removed.error());
    if (removed->empty()) fmt::print(out, "no helper file on brick {}\n", brick);
    for (const auto& n : *removed) fmt::print(out, "deleted      {}\n", n);
    return 0;
  }
  const bool tty = ::isatty(::fileno(err));
  auto installed = helper.install(rxe, [&](std::uint32_t done, std::uint32_t total) {
    if (tty) {
      fmt::print(err, "\ruploading {} {:6}/{} bytes", protocol::helper::kFileName, done, total);
      std::fflush(err);
    }
  }, o.force);
  if (tty) fmt::print(err, "\n");
  if (!installed) return fail(installed.error());
  for (const auto& n : installed->deleted) fmt::print(out, "deleted      {}\n", n);
  if (installed->uploaded) {
    fmt::print(out, "uploaded     {} ({} bytes in {} WRITE telegrams)\n", protocol::helper::kFileName,
               installed->bytes, installed->telegrams);
  } else {
    fmt::print(out, "up to date   {} ({} bytes) is on the brick already\n", protocol::helper::kFileName,
               installed->bytes);
  }
  return 0;
}

}  // namespace nxtloop::daemon
