// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/loop/controller_choice.hpp"

#include <fmt/format.h>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "control/gain_limits.hpp"

namespace nxtloop::daemon {
namespace {

bool ends_with(std::string_view s, std::string_view tail) {
  if (s.size() < tail.size()) return false;
  for (std::size_t i = 0; i < tail.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(s[s.size() - tail.size() + i])) != tail[i]) return false;
  }
  return true;
}

constexpr const char* kExpected = "expected fuzzy-pd, pid, or a fuzzy system in a file ending .fll or .fis";

}  // namespace

const char* ControllerChoice::kind_name() const noexcept {
  switch (kind) {
    case ControllerKind::FuzzyPd: return "fuzzy-pd";
    case ControllerKind::Pid: return "pid";
    case ControllerKind::Fll: return "fll";
    case ControllerKind::Fis: return "fis";
  }
  return "?";
}

std::string ControllerChoice::name() const {
  if (kind == ControllerKind::FuzzyPd || kind == ControllerKind::Pid) return kind_name();
  return std::filesystem::path{spec}.filename().string();
}

std::string describe(const ControllerChoice& c) {
  switch (c.kind) {
    case ControllerKind::FuzzyPd: return "fuzzy-pd (the paper's fuzzy PD, built in)";
    case ControllerKind::Pid:
      return c.pid ? fmt::format("pid (KP {:g}, KI {:g}, KD {:g})", (*c.pid)[0], (*c.pid)[1], (*c.pid)[2])
                   : std::string{"pid (the fuzzy PD's linear equivalent near zero error)"};
    case ControllerKind::Fll:
    case ControllerKind::Fis:
      return fmt::format("{} ({}, {} rules, evaluated by fuzzylite {})", c.name(),
                         c.kind == ControllerKind::Fll ? "FLL" : "FIS", c.file ? c.file->rules() : 0,
                         control::fuzzylite_version());
  }
  return c.spec;
}

Result<std::array<double, 3>, std::string> parse_pid_gains(std::string_view text) {
  std::array<double, 3> g{};
  std::string_view rest = text;
  for (int i = 0; i < 3; ++i) {
    const auto comma = rest.find(',');
    if ((i < 2) != (comma != std::string_view::npos)) break;
    const std::string_view part = rest.substr(0, comma);
    const auto [end, ec] = std::from_chars(part.data(), part.data() + part.size(), g[i]);
    if (ec != std::errc{} || end != part.data() + part.size() || part.empty() || !std::isfinite(g[i])) break;
    if (i == 2) return g;
    rest = rest.substr(comma + 1);
  }
  return fmt::format("--pid: expected KP,KI,KD, three finite numbers (e.g. 1.5,0,0.02), not \"{}\"", text);
}

namespace {

using control::FuzzyliteLimits;

std::string too_big(const std::string& name, std::uintmax_t bytes) {
  return fmt::format("{}: {} bytes: a controller's text is at most {} bytes (16 KiB)", name, bytes,
                     FuzzyliteLimits::kMostBytes);
}

// Both the command line's file and the API's text come here; load() checks the rest of the
// limits (control/fuzzylite_controller.hpp, FuzzyliteLimits).
Result<std::shared_ptr<const control::FuzzyliteController>, std::string> load_text(const std::string& name,
                                                                                 std::string_view text) {
  if (text.size() > FuzzyliteLimits::kMostBytes) return too_big(name, text.size());
  const bool fll = ends_with(name, ".fll");
  auto loaded = control::FuzzyliteController::load(text, fll ? control::FuzzyFormat::Fll : control::FuzzyFormat::Fis);
  if (!loaded.controller) {
    return loaded.line > 0 ? fmt::format("{}:{}: {}", name, loaded.line, loaded.error)
                           : fmt::format("{}: {}", name, loaded.error);
  }
  return std::shared_ptr<const control::FuzzyliteController>{std::move(loaded.controller)};
}

}  // namespace

namespace {

struct FileText {
  std::string text;
};

Result<FileText, std::string> read_file(const std::string& path) {
  if (!ends_with(path, ".fll") && !ends_with(path, ".fis")) return fmt::format("{}: {}", path, kExpected);
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) return fmt::format("{}: is a folder: {}", path, kExpected);
  // Not read at all past the limit.
  if (const auto bytes = std::filesystem::file_size(path, ec); !ec && bytes > FuzzyliteLimits::kMostBytes) {
    return too_big(path, bytes);
  }
  std::ifstream in{path, std::ios::binary};
  if (!in) return fmt::format("{}: cannot read it: {}", path, std::strerror(errno));
  std::ostringstream text;
  text << in.rdbuf();
  return FileText{text.str()};
}

}  // namespace

Result<std::shared_ptr<const control::FuzzyliteController>, std::string> load_controller_file(const std::string& path) {
  auto text = read_file(path);
  if (!text) return text.error();
  return load_text(path, text->text);
}

Result<ControllerChoice, std::string> controller_from_text(const std::string& name, std::string_view text) {
  if (!ends_with(name, ".fll") && !ends_with(name, ".fis")) {
    return fmt::format("\"{}\": a fuzzy system's name ends .fll or .fis", name);
  }
  if (name.size() > 64 || name.find('/') != std::string::npos) return std::string{"a file name of at most 64 characters, without '/'"};
  auto file = load_text(name, text);
  if (!file) return file.error();
  ControllerChoice c;
  c.kind = ends_with(name, ".fll") ? ControllerKind::Fll : ControllerKind::Fis;
  c.spec = name;
  c.file = std::move(*file);
  c.text_hash = std::hash<std::string_view>{}(text);
  return c;
}

Result<ControllerChoice, std::string> choose_controller(std::string_view spec, std::string_view pid_gains) {
  if (pid_gains.empty()) return choose_controller(spec, std::nullopt);
  if (spec != "pid") return std::string{"--pid goes with --controller pid"};
  auto g = parse_pid_gains(pid_gains);
  if (!g) return g.error();
  return choose_controller(spec, *g);
}

Result<ControllerChoice, std::string> choose_controller(std::string_view spec, std::optional<std::array<double, 3>> pid) {
  ControllerChoice c;
  c.spec = std::string{spec};
  if (spec == "fuzzy-pd") {
    c.kind = ControllerKind::FuzzyPd;
  } else if (spec == "pid") {
    c.kind = ControllerKind::Pid;
  } else if (ends_with(spec, ".fll") || ends_with(spec, ".fis")) {
    c.kind = ends_with(spec, ".fll") ? ControllerKind::Fll : ControllerKind::Fis;
    auto text = read_file(c.spec);
    if (!text) return text.error();
    auto file = load_text(c.spec, text->text);
    if (!file) return file.error();
    c.file = std::move(*file);
    c.text_hash = std::hash<std::string>{}(text->text);
  } else {
    return fmt::format("--controller \"{}\": {}", spec, kExpected);
  }
  if (pid) {
    if (c.kind != ControllerKind::Pid) return std::string{"--pid goes with --controller pid"};
    if (!std::isfinite((*pid)[0]) || !std::isfinite((*pid)[1]) || !std::isfinite((*pid)[2])) {
      return std::string{"--pid: expected KP,KI,KD, three finite numbers"};
    }
    // The ranges (control/gain_limits.hpp): --pid, the configuration's pid = [...], the API's.
    if (auto why = control::check_pid_gains((*pid)[0], (*pid)[1], (*pid)[2])) return "--pid: " + *why;
    c.pid = pid;
  }
  return c;
}

}  // namespace nxtloop::daemon
