// SPDX-License-Identifier: GPL-3.0-or-later
// The classroom service's HTTP API (cpp-httplib), JSON in and out (nlohmann-json):
//   GET  /api/robots                    every robot: name, brick, state, experiment, target, latest telemetry
//   GET  /api/robots/{name}
//   POST /api/robots/{name}/setpoint    {"target_deg": N} or {"waypoints": [[x, y], ...]}
//   POST /api/robots/{name}/gains       {"ge": .., "gr": .., "gu": ..}
//   POST /api/robots/{name}/start, /stop
//   GET  /api/robots/{name}/telemetry   Server-Sent Events, one `data: {json}` per cycle, 20 a second at most
//   GET  /metrics                       Prometheus text, names prefixed nxtloop_
// Malformed JSON, wrong types and out-of-range values get 400 with a message and change
// nothing; an unknown robot 404; bodies over 16 KiB 413. With a token, every request needs
// "Authorization: Bearer <token>" (compared in constant time), else 401.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "daemon/classroom_config.hpp"
#include "daemon/classroom_robot.hpp"

namespace httplib {
class Server;
struct Request;
struct Response;
}

namespace nxtloop::daemon {

class HttpApi {
 public:
  HttpApi(const ServerSettings& settings, std::vector<std::unique_ptr<ClassroomRobot>>& robots);
  ~HttpApi();
  // Binds the listening socket; port 0 picks a free one. Returns the port, or -1.
  int bind(const std::string& host, int port);
  // Serves until stop(); call after bind.
  void serve();
  void stop();

 private:
  ClassroomRobot* find(const std::string& name);
  ClassroomRobot* robot_or_404(const httplib::Request& req, httplib::Response& res);
  ServerSettings settings_;
  std::vector<std::unique_ptr<ClassroomRobot>>& robots_;
  std::unique_ptr<httplib::Server> server_;
};

// Equal strings in a time that depends only on their lengths.
bool constant_time_equal(const std::string& a, const std::string& b);

}  // namespace nxtloop::daemon
