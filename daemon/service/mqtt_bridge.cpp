// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/service/mqtt_bridge.hpp"

#include <fmt/format.h>
#include <mosquitto.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <nlohmann/json.hpp>

#include "daemon/service/robot_commands.hpp"
#include "daemon/service/robot_json.hpp"
#include "protocol/logging.hpp"

namespace nxtloop::daemon {

using nlohmann::json;
using namespace std::chrono_literals;

namespace {

constexpr auto kPublishEvery = 50ms;  // the SSE stream's poll: telemetry at most 20 a second
constexpr auto kCountersEvery = 1s;   // a state whose only change is its counters

std::string host_name() {
  char name[256] = {};
  if (::gethostname(name, sizeof name - 1) != 0 || name[0] == '\0') return "host";
  std::string s = name;
  for (auto& c : s) {
    if (c == '/' || c == '+' || c == '#') c = '_';
  }
  return s;
}

struct LibraryInit {
  LibraryInit() { mosquitto_lib_init(); }
  ~LibraryInit() { mosquitto_lib_cleanup(); }
};
void init_library() { static LibraryInit once; }

}  // namespace

MqttBridge::MqttBridge(MqttSettings settings, std::vector<std::unique_ptr<ClassroomRobot>>& robots)
    : settings_(std::move(settings)), robots_(robots) {
  client_id_ = settings_.client_id.empty() ? "nxtloopd-" + host_name() : settings_.client_id;
  daemon_topic_ = fmt::format("nxtloop/{}/daemon/{}", settings_.site, client_id_);
}

MqttBridge::~MqttBridge() { stop(); }

std::string MqttBridge::topic(const std::string& robot, const std::string& leaf) const {
  return fmt::format("nxtloop/{}/{}/{}", settings_.site, robot, leaf);
}

Result<void, std::string> MqttBridge::start() {
  init_library();
  mosq_ = mosquitto_new(client_id_.c_str(), true, this);
  if (mosq_ == nullptr) return std::string{"[mqtt]: cannot make an MQTT client (out of memory?)"};
  mosquitto_int_option(mosq_, MOSQ_OPT_PROTOCOL_VERSION, MQTT_PROTOCOL_V311);
  mosquitto_connect_callback_set(mosq_, &MqttBridge::on_connect);
  mosquitto_disconnect_callback_set(mosq_, &MqttBridge::on_disconnect);
  mosquitto_message_callback_set(mosq_, &MqttBridge::on_message);
  mosquitto_reconnect_delay_set(mosq_, 1, 8, true);
  if (mosquitto_will_set(mosq_, daemon_topic_.c_str(), 7, "offline", 1, true) != MOSQ_ERR_SUCCESS) {
    return std::string{"[mqtt]: the last will could not be set"};
  }
  if (!settings_.username.empty() &&
      mosquitto_username_pw_set(mosq_, settings_.username.c_str(),
                                settings_.password.empty() ? nullptr : settings_.password.c_str()) != MOSQ_ERR_SUCCESS) {
    return std::string{"[mqtt]: the username could not be set"};
  }
  if (settings_.tls) {
    const int rc = mosquitto_tls_set(mosq_, settings_.ca_file.empty() ? nullptr : settings_.ca_file.c_str(),
                                     settings_.ca_file.empty() ? "/etc/ssl/certs" : nullptr,
                                     settings_.cert_file.empty() ? nullptr : settings_.cert_file.c_str(),
                                     settings_.key_file.empty() ? nullptr : settings_.key_file.c_str(), nullptr);
    if (rc != MOSQ_ERR_SUCCESS) {
      return fmt::format("[mqtt]: TLS: {} (ca_file, cert_file, key_file)", mosquitto_strerror(rc));
    }
  }
  publisher_ = std::thread{[this] { publish_loop(); }};
  commander_ = std::thread{[this] { command_loop(); }};
  return {};
}

void MqttBridge::stop() {
  if (mosq_ == nullptr || stopping_.exchange(true)) return;
  commands_cv_.notify_all();
  if (publisher_.joinable()) publisher_.join();
  if (commander_.joinable()) commander_.join();
  if (connected_.load()) {
    int mid = 0;
    mosquitto_publish(mosq_, &mid, daemon_topic_.c_str(), 7, "offline", 1, true);
  }
  mosquitto_disconnect(mosq_);
  if (loop_started_) mosquitto_loop_stop(mosq_, false);
  mosquitto_destroy(mosq_);
  mosq_ = nullptr;
}

void MqttBridge::publish(const std::string& t, const std::string& payload, int qos, bool retain) {
  if (mosquitto_publish(mosq_, nullptr, t.c_str(), static_cast<int>(payload.size()), payload.data(), qos, retain) ==
      MOSQ_ERR_SUCCESS) {
    counters_.published.fetch_add(1, std::memory_order_relaxed);
  }
}

void MqttBridge::on_connect(mosquitto* m, void* self, int rc) {
  auto* b = static_cast<MqttBridge*>(self);
  if (rc != 0) {
    logging::get("daemon.mqtt")->warn("mqtt: {} refused the connection: {}", b->settings_.url, mosquitto_connack_string(rc));
    return;
  }
  b->counters_.connects.fetch_add(1);
  b->connected_ = true;
  mosquitto_publish(m, nullptr, b->daemon_topic_.c_str(), 6, "online", 1, true);
  for (const auto& r : b->robots_) {
    const auto t = b->topic(r->name(), "cmd/+");
    mosquitto_subscribe(m, nullptr, t.c_str(), 1);
  }
  b->republish_ = true;  // a restarted broker has lost the retained states
  logging::get("daemon.mqtt")->info("mqtt: connected to {} as {}", b->settings_.url, b->client_id_);
}

void MqttBridge::on_disconnect(mosquitto*, void* self, int rc) {
  auto* b = static_cast<MqttBridge*>(self);
  b->connected_ = false;
  b->counters_.disconnects.fetch_add(1);
  if (rc != 0 && !b->stopping_.load()) logging::get("daemon.mqtt")->warn("mqtt: lost {}; reconnecting", b->settings_.url);
}

void MqttBridge::on_message(mosquitto*, void* self, const mosquitto_message* message) {
  auto* b = static_cast<MqttBridge*>(self);
  // nxtloop/<site>/<robot>/cmd/<verb>
  const std::string t = message->topic;
  const std::string prefix = fmt::format("nxtloop/{}/", b->settings_.site);
  if (t.rfind(prefix, 0) != 0) return;
  const auto rest = t.substr(prefix.size());
  const auto slash = rest.find("/cmd/");
  if (slash == std::string::npos) return;
  Command c{rest.substr(0, slash), rest.substr(slash + 5),
            std::string{static_cast<const char*>(message->payload), static_cast<std::size_t>(message->payloadlen)}};
  {
    std::lock_guard lock{b->commands_mutex_};
    if (b->commands_.size() >= 256) return;  // a flood: dropped (QoS 1 does not promise a queue)
    b->commands_.push_back(std::move(c));
  }
  b->commands_cv_.notify_one();
}

void MqttBridge::command_loop() {
  for (;;) {
    Command c;
    {
      std::unique_lock lock{commands_mutex_};
      commands_cv_.wait(lock, [&] { return stopping_.load() || !commands_.empty(); });
      if (stopping_.load()) return;
      c = std::move(commands_.front());
      commands_.pop_front();
    }
    ClassroomRobot* robot = nullptr;
    for (auto& r : robots_) {
      if (r->name() == c.robot) robot = r.get();
    }
    if (robot == nullptr) continue;  // not ours: we did not subscribe to it
    counters_.commands.fetch_add(1);
    json reply;
    const json body = c.payload.empty() ? json::object() : json::parse(c.payload, nullptr, false);
    if (body.is_discarded() || (!body.is_object() && !c.payload.empty())) {
      reply = {{"ok", false}, {"verb", c.verb}, {"error", "the body must be a JSON object"}};
    } else {
      const auto answer = run_robot_command(*robot, c.verb, body.is_object() ? body : json::object());
      if (answer.status == 200) {
        reply = answer.body;
        reply["verb"] = c.verb;
      } else {
        reply = {{"ok", false}, {"verb", c.verb}, {"error", answer.error}};
      }
      if (body.is_object() && body.contains("id")) reply["id"] = body["id"];
    }
    if (!reply.value("ok", false)) counters_.refused_commands.fetch_add(1);
    publish(topic(c.robot, "reply"), reply.dump(-1, ' ', false, json::error_handler_t::replace), 1, false);
  }
}

// The first connection: tried from the publisher's thread, 1 s, 2 s, ... 8 s apart, until the
// broker is there; then libmosquitto's own thread runs the client and reconnects by itself
// (mosquitto_reconnect_delay_set). (A first mosquitto_connect_async that fails leaves no
// loop to retry it.)
bool MqttBridge::try_first_connection() {
  const int rc = mosquitto_connect_async(mosq_, settings_.host.c_str(), settings_.port, 10);
  if (rc != MOSQ_ERR_SUCCESS) {
    if (!warned_) {
      logging::get("daemon.mqtt")->warn("mqtt: {} not reachable ({}); retrying in the background", settings_.url,
                                        rc == MOSQ_ERR_ERRNO ? std::strerror(errno) : mosquitto_strerror(rc));
      warned_ = true;
    }
    return false;
  }
  if (const int loop = mosquitto_loop_start(mosq_); loop != MOSQ_ERR_SUCCESS) {
    logging::get("daemon.mqtt")->warn("mqtt: {}", mosquitto_strerror(loop));
    return false;
  }
  loop_started_ = true;
  return true;
}

void MqttBridge::publish_loop() {
  struct Seen {
    std::uint64_t sequence = 0;
    std::string state;  // the last state published, without its counters and telemetry
    std::chrono::steady_clock::time_point at{};
  };
  std::map<std::string, Seen> seen;
  auto next = std::chrono::steady_clock::now();
  auto retry_at = next;
  auto retry_gap = std::chrono::milliseconds{1000};
  bool viewing = false;
  std::vector<TelemetryRow> rows;
  while (!stopping_.load()) {
    next += kPublishEvery;
    std::this_thread::sleep_until(next);
    if (!loop_started_ && std::chrono::steady_clock::now() >= retry_at) {
      if (!try_first_connection()) {
        retry_at = std::chrono::steady_clock::now() + retry_gap;
        retry_gap = std::min(retry_gap * 2, std::chrono::milliseconds{8000});
      }
    }
    // While the broker listens, the robots' rows come as often as for an open SSE stream.
    if (connected_.load() != viewing) {
      viewing = !viewing;
      for (auto& r : robots_) viewing ? r->add_viewer() : r->remove_viewer();
    }
    if (!connected_.load()) continue;
    const bool all = republish_.exchange(false);
    const auto now = std::chrono::steady_clock::now();
    for (auto& r : robots_) {
      auto& s = seen[r->name()];
      RobotState state{};
      // Every sample since the last poll, one message each; the first poll after a
      // connection starts from now (a broker keeps no history of telemetry).
      if (s.sequence == 0 || all) {
        std::uint64_t newest = 0;
        r->row_after(0, newest, state);
        s.sequence = std::max(s.sequence, newest);
      }
      r->rows_after(s.sequence, s.sequence, state, rows);
      for (const auto& row : rows) publish(topic(r->name(), "telemetry"), telemetry_json(row, state).dump(), 0, false);
      auto body = robot_json(r->snapshot(), r->metrics());
      body["daemon"] = client_id_;  // which daemon owns it (and answers its commands)
      auto key = body;
      key.erase("telemetry");
      key.erase("counters");
      const auto text = key.dump();
      if (all || text != s.state || now - s.at >= kCountersEvery) {
        publish(topic(r->name(), "state"), body.dump(), 1, true);
        s.state = text;
        s.at = now;
      }
    }
  }
  if (viewing) {
    for (auto& r : robots_) r->remove_viewer();
  }
}

}  // namespace nxtloop::daemon
