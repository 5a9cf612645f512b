// SPDX-License-Identifier: GPL-3.0-or-later
// A daemon's robots on an MQTT broker ([mqtt] in the configuration), through libmosquitto
// (Debian's libmosquitto-dev), so that several daemons make one classroom:
//
//   nxtloop/<site>/<robot>/state       retained: the object GET /api/robots/{name} returns,
//                                      when it changes (its counters at most once a second)
//   nxtloop/<site>/<robot>/telemetry   QoS 0: one object per sample (every sample, up to the
//                                      robot's rate), the SSE event's fields, sent every 50 ms
//   nxtloop/<site>/<robot>/cmd/<verb>  QoS 1, to the daemon: setpoint, gains, controller,
//                                      start, stop, with the HTTP API's JSON body
//   nxtloop/<site>/<robot>/reply       QoS 1: {"ok": true, "verb": ..., ...} or {"ok": false,
//                                      "verb": ..., "error": "..."} ("id" echoed if given)
//   nxtloop/<site>/daemon/<client id>  retained "online"; "offline" as the last will
//
// Control never waits on the broker: libmosquitto's own thread talks to it and reconnects
// (its exponential backoff, 1 to 8 s), the publisher thread reads the robots' snapshots, and
// each robot's commands run on a thread of that robot's (a stop waits for its run's end, up
// to a second, without holding another robot's stop). A robot's name must be unique in its
// site: a retained state of the same name from another daemon is reported (the log, the
// counter) and its commands are still answered by both.
#pragma once

#include <atomic>
#include <condition_variable>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "daemon/service/classroom_config.hpp"
#include "daemon/service/classroom_robot.hpp"
#include "protocol/result.hpp"

struct mosquitto;
struct mosquitto_message;

namespace nxtloop::daemon {

struct MqttCounters {
  std::atomic<std::uint64_t> connects{0}, disconnects{0}, published{0}, commands{0}, refused_commands{0};
  std::atomic<std::uint64_t> duplicate_names{0};  // robots of ours another daemon also has
};

class MqttBridge {
 public:
  MqttBridge(MqttSettings settings, std::vector<std::unique_ptr<ClassroomRobot>>& robots);
  ~MqttBridge();
  MqttBridge(const MqttBridge&) = delete;
  MqttBridge& operator=(const MqttBridge&) = delete;

  // Sets the client up and starts connecting (a broker that is not there yet is retried);
  // fails only on a bad setting (a TLS file that cannot be read).
  Result<void, std::string> start();
  // "offline" published, disconnected, threads joined.
  void stop();
  bool connected() const { return connected_.load(); }
  const MqttCounters& counters() const { return counters_; }
  const std::string& client_id() const { return client_id_; }

 private:
  static void on_connect(mosquitto*, void* self, int rc);
  static void on_disconnect(mosquitto*, void* self, int rc);
  static void on_message(mosquitto*, void* self, const mosquitto_message* message);
  void publish_loop();
  bool try_first_connection();
  void command_loop(std::size_t robot);
  void publish(const std::string& topic, const std::string& payload, int qos, bool retain);
  std::string topic(const std::string& robot, const std::string& leaf) const;

  MqttSettings settings_;
  std::vector<std::unique_ptr<ClassroomRobot>>& robots_;
  std::string client_id_;
  std::string daemon_topic_;
  mosquitto* mosq_ = nullptr;
  std::atomic<bool> connected_{false};
  std::atomic<bool> republish_{false};  // after a (re)connection: every state again
  std::atomic<bool> stopping_{false};
  bool loop_started_ = false;  // the publisher's thread only (then stop, after it is joined)
  bool warned_ = false;
  MqttCounters counters_;
  std::thread publisher_;
  struct Command {
    std::string verb, payload;
    bool oversized = false;  // over kMaxJsonBytes: refused, its payload not kept
  };
  // One lane a robot: its queue and its thread.
  struct Lane {
    std::mutex mutex;
    std::condition_variable cv;
    std::deque<Command> commands;
    std::thread thread;
  };
  std::vector<std::unique_ptr<Lane>> lanes_;
  std::mutex duplicates_mutex_;
  std::vector<std::string> duplicates_reported_;
};

}  // namespace nxtloop::daemon
