// SPDX-License-Identifier: GPL-3.0-or-later
// Which controller a run uses: `--controller fuzzy-pd|pid|FILE.fll|FILE.fis` on `nxtloop run`
// and `nxtloop compare`, `controller = ...` per robot in nxtloopd and its API. Parsed and a
// file loaded (and checked) here, once; the experiment makes its laws' controllers from it.
#pragma once

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "control/controller.hpp"
#include "control/fuzzylite_controller.hpp"
#include "protocol/result.hpp"

namespace nxtloop::daemon {

enum class ControllerKind { FuzzyPd, Pid, Fll, Fis };

struct ControllerChoice {
  ControllerKind kind = ControllerKind::FuzzyPd;
  std::string spec = "fuzzy-pd";  // as given: fuzzy-pd, pid or the file's path
  // --pid KP,KI,KD; without it the PID is the fuzzy PD's linear equivalent near the origin
  // (control::linear_equivalent), in the law's units.
  std::optional<std::array<double, 3>> pid;
  // The loaded file (FLL or FIS); each law evaluates its own clone.
  std::shared_ptr<const control::FuzzyliteController> file;
  std::size_t text_hash = 0;  // of the file's text: tells two versions of one file apart

  // "fuzzy-pd", "pid", "fll" or "fis".
  const char* kind_name() const noexcept;
  // What to show: "fuzzy-pd", "pid" or the file's name without its folder.
  std::string name() const;
};

// One line: "fuzzy-pd (the paper's fuzzy PD, built in)", "pid (KP 1.5, KI 0, KD 0.0225)"
// or "pd9.fll (FLL, 9 rules, evaluated by fuzzylite 6.0)".
std::string describe(const ControllerChoice& c);

// `spec` as the option gives it; `pid_gains` ("KP,KI,KD", or empty) only with pid. The
// error is one line: "FILE:LINE: what is wrong: what is expected" for a file.
Result<ControllerChoice, std::string> choose_controller(std::string_view spec, std::string_view pid_gains = {});
// The same with the PID's gains as numbers (the configuration's pid = [...], the API's).
Result<ControllerChoice, std::string> choose_controller(std::string_view spec, std::optional<std::array<double, 3>> pid);

// "KP,KI,KD": three finite numbers.
Result<std::array<double, 3>, std::string> parse_pid_gains(std::string_view text);

// A fuzzy system sent as text (the service's API): `name` ends .fll or .fis and names it in
// errors and in the robot's description.
Result<ControllerChoice, std::string> controller_from_text(const std::string& name, std::string_view text);

// Loads FLL or FIS text (format from `path`'s extension, which names it in errors).
Result<std::shared_ptr<const control::FuzzyliteController>, std::string> load_controller_file(const std::string& path);

}  // namespace nxtloop::daemon
