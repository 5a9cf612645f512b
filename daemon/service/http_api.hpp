// SPDX-License-Identifier: GPL-3.0-or-later
// The classroom service's HTTP API (cpp-httplib), JSON in and out (nlohmann-json):
//   GET  /api/robots                    every robot: name, brick, state, experiment, target, latest telemetry
//   GET  /api/robots/{name}
//   POST /api/robots/{name}/setpoint    {"target_deg": N} or {"waypoints": [[x, y], ...]}
//   POST /api/robots/{name}/gains       {"ge": .., "gr": .., "gu": ..}
//   POST /api/robots/{name}/start, /stop
//   GET  /api/robots/{name}/telemetry   Server-Sent Events, one `data: {json}` per new row, 20 a second at most
//   GET  /metrics                       Prometheus text, names prefixed nxtloop_
// Malformed JSON, wrong types and out-of-range values get 400 with a message and change
// nothing; an unknown robot 404; bodies over 16 KiB 413. With a token, every request needs
// "Authorization: Bearer <token>" (compared in constant time), else 401. POST .../stop
// answers when the run has ended (at most a second): {"ok", "state", "motors_stopped"}.
// The sockets, streams, timeouts and the order requests are served in: daemon/service/http_server.hpp.
#pragma once

#include <chrono>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "daemon/service/classroom_config.hpp"
#include "daemon/service/classroom_robot.hpp"

#include "protocol/result.hpp"

namespace httplib {
struct Request;
struct Response;
}

namespace nxtloop::daemon {

struct EventCache;

struct RequestHead;
struct StreamOpening;
struct HttpCounters;
class HttpRouter;
class HttpServer;

class HttpApi {
 public:
  HttpApi(const ServerSettings& settings, std::vector<std::unique_ptr<ClassroomRobot>>& robots);
  ~HttpApi();
  // Binds the listening socket (and loads the TLS certificate, if configured); port 0
  // picks a free one. Returns the port, or what failed.
  Result<int, std::string> bind(const std::string& host, int port);
  // Serves until stop(); call after bind.
  void serve();
  // With a broker: what GET /api/config tells the dashboard (the site, the broker's
  // websockets address, this daemon's client id). Call before serve.
  void set_broker(std::string site, std::string websocket_url, std::string daemon);
  // The robots' shared runtime (robot_loop "fibers"): its wake-ups in /metrics. Call before serve.
  void set_runtime(const RobotRuntime* runtime) { runtime_ = runtime; }
  void stop();
  // After serve() returned: whether the request workers finished within `bound`
  // (HttpServer::quiesce).
  bool quiesce(std::chrono::milliseconds bound);
  const HttpCounters& counters() const;

 private:
  StreamOpening open_stream(const RequestHead& head);
  // Start, stop, setpoint and gains, answered on the server's loop with no worker
  // (HttpHooks::control); a stop answers when the run has ended, or after kStopAnswerBound.
  bool handle_control(const RequestHead& head, std::string_view body, std::function<void(int, std::string)> respond);
  void expire_stops();
  static constexpr std::chrono::milliseconds kStopAnswerBound{1000};
  struct PendingStop {
    ClassroomRobot* robot;
    std::function<void(int, std::string)> respond;
    std::chrono::steady_clock::time_point deadline;
  };
  std::mutex stops_mutex_;
  std::vector<PendingStop> pending_stops_;
  bool authorised(const std::string& authorization) const;
  ClassroomRobot* find(const std::string& name);
  ClassroomRobot* robot_or_404(const httplib::Request& req, httplib::Response& res);
  ServerSettings settings_;
  std::vector<std::unique_ptr<ClassroomRobot>>& robots_;
  const RobotRuntime* runtime_ = nullptr;
  std::unique_ptr<HttpRouter> router_;
  std::unique_ptr<HttpServer> server_;
  std::mutex surface_mutex_;
  std::string broker_site_, broker_websocket_, broker_daemon_;
  std::vector<std::unique_ptr<EventCache>> caches_;  // one a robot, for the telemetry streams  // one surface drawn at a time (a Python process)
};

// Where the dashboard's files are: $NXTLOOP_DASHBOARD, the installed copy, or the build's.
std::string dashboard_dir();

// Equal strings in a time that depends only on their lengths.
bool constant_time_equal(const std::string& a, const std::string& b);

}  // namespace nxtloop::daemon
