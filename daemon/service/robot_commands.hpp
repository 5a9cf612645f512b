// SPDX-License-Identifier: GPL-3.0-or-later
// A robot's commands, checked the one way whichever way they arrive (the HTTP API's POSTs,
// the MQTT bridge's cmd topics): setpoint, gains, controller, start and stop, each with the
// API's JSON body.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "daemon/service/classroom_robot.hpp"

namespace nxtloop::daemon {

struct CommandAnswer {
  int status = 200;     // 200, or 400 (a bad body) / 404 (an unknown verb)
  std::string error;    // when status != 200: one line
  nlohmann::json body;  // when 200: {"ok": true, ...}
};

// The verbs: "setpoint" {"target_deg": N} | {"waypoints": [[x, y], ...]}; "gains" {"ge",
// "gr", "gu"}; "controller" {"kind": "fuzzy-pd"} | {"kind": "pid", "pid": [KP, KI, KD]} |
// {"kind": "fll"|"fis", "name": "mine.fll", "text": "..."}; "start" and "stop" (no body, or
// any JSON object;
// stop answers once the run has ended, at most a second, with the state and whether the
// brick confirmed the motors stopped).
CommandAnswer run_robot_command(ClassroomRobot& robot, std::string_view verb, const nlohmann::json& body);

// A stop's answer: {"ok": true, "state": ..., "motors_stopped": ...}.
nlohmann::json stop_answer(const ClassroomRobot::Stopped& stopped);

}  // namespace nxtloop::daemon
