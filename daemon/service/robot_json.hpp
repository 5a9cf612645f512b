// SPDX-License-Identifier: GPL-3.0-or-later
// A robot as JSON, the one way the HTTP API and the MQTT bridge show it: its state object
// (GET /api/robots/{name}, the retained nxtloop/<site>/<robot>/state) and a telemetry row
// (an SSE event, a message on nxtloop/<site>/<robot>/telemetry).
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "daemon/service/classroom_robot.hpp"

namespace nxtloop::daemon {

nlohmann::json telemetry_json(const TelemetryRow& row, RobotState state);
nlohmann::json robot_json(const ClassroomRobot::Snapshot& snapshot, RobotMetrics& metrics);
// An emulated brick's fault campaign so far, or null.
nlohmann::json campaign_json(const ClassroomRobot& robot);
// What the robot's control surface depends on, as 16 hex digits.
std::string surface_key(const ClassroomRobot::Snapshot& snapshot);

}  // namespace nxtloop::daemon
