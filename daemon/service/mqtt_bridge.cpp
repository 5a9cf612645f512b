// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/service/mqtt_bridge.hpp"

#include <fmt/format.h>
#include <mosquitto.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <nlohmann/json.hpp>

#include "daemon/service/bounded_json.hpp"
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
  for (std::size_t i = 0; i < robots_.size(); ++i) {
    lanes_.push_back(std::make_unique<Lane>());
    lanes_.back()->thread = std::thread{[this, i] { command_loop(i); }};
  }
  return {};
}

void MqttBridge::stop() {
  if (mosq_ == nullptr || stopping_.exchange(true)) return;
  if (publisher_.joinable()) publisher_.join();
  for (auto& lane : lanes_) {
    {
      std::lock_guard lock{lane->mutex};
    }
    lane->cv.notify_all();
    if (lane->thread.joinable()) lane->thread.join();
  }
  if (connected_.load()) {
    int mid = 0;
    mosquitto_publish(mosq_, &mid, daemon_topic_.c_str(), 7, "offline", 1, true);
  }
  mosquitto_disconnect(mosq_);
  // Not connected: libmosquitto's thread may be inside a reconnection's connect() to a
  // broker that does not answer (minutes): it is cancelled rather than waited for.
  if (loop_started_) mosquitto_loop_stop(mosq_, !connected_.load());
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
    // A state of the same robot name from another daemon (retained): two robots, one name.
    const auto state = b->topic(r->name(), "state");
    mosquitto_subscribe(m, nullptr, state.c_str(), 0);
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
  // nxtloop/<site>/<robot>/cmd/<verb>, or nxtloop/<site>/<robot>/state
  const std::string t = message->topic;
  const std::string prefix = fmt::format("nxtloop/{}/", b->settings_.site);
  if (t.rfind(prefix, 0) != 0) return;
  const auto rest = t.substr(prefix.size());
  // A payload over the HTTP body's limit is not copied, nor parsed: a command gets its
  // refusal (its verb's lane answers it), a state is ignored.
  const bool oversized = message->payloadlen < 0 || static_cast<std::size_t>(message->payloadlen) > kMaxJsonBytes;
  const std::string payload = oversized ? std::string{}
                                        : std::string{static_cast<const char*>(message->payload),
                                                      static_cast<std::size_t>(message->payloadlen)};
  if (rest.ends_with("/state")) {
    if (oversized) return;
    const auto name = rest.substr(0, rest.size() - 6);
    const auto parsed = parse_bounded_json(payload);
    const json body = parsed ? *parsed : json{};
    const std::string owner = body.is_object() && body.contains("daemon") && body["daemon"].is_string()
                                  ? body["daemon"].get<std::string>()
                                  : std::string{};
    if (!owner.empty() && owner != b->client_id_) {
      std::lock_guard lock{b->duplicates_mutex_};
      if (std::find(b->duplicates_reported_.begin(), b->duplicates_reported_.end(), name) ==
          b->duplicates_reported_.end()) {
        b->duplicates_reported_.push_back(name);
        b->counters_.duplicate_names.fetch_add(1);
        logging::get("daemon.mqtt")
            ->warn("mqtt: robot '{}' is also daemon '{}''s in site '{}': robot names must be unique in a site "
                   "(both daemons take its commands)",
                   name, owner, b->settings_.site);
      }
    }
    return;
  }
  const auto slash = rest.find("/cmd/");
  if (slash == std::string::npos) return;
  const auto robot = rest.substr(0, slash);
  for (std::size_t i = 0; i < b->robots_.size(); ++i) {
    if (b->robots_[i]->name() != robot || i >= b->lanes_.size()) continue;
    auto& lane = *b->lanes_[i];
    {
      std::lock_guard lock{lane.mutex};
      if (lane.commands.size() >= 64) return;  // a flood: dropped (QoS 1 does not promise a queue)
      lane.commands.push_back({rest.substr(slash + 5), payload, oversized});
    }
    lane.cv.notify_one();
  }
}

void MqttBridge::command_loop(std::size_t index) {
  auto& lane = *lanes_[index];
  ClassroomRobot& robot = *robots_[index];
  for (;;) {
    Command c;
    {
      std::unique_lock lock{lane.mutex};
      lane.cv.wait(lock, [&] { return stopping_.load() || !lane.commands.empty(); });
      if (stopping_.load()) return;
      c = std::move(lane.commands.front());
      lane.commands.pop_front();
    }
    counters_.commands.fetch_add(1);
    json reply;
    auto parsed = c.oversized ? Result<json, std::string>{fmt::format("a command's payload is at most {} KiB",
                                                                        kMaxJsonBytes / 1024)}
                  : c.payload.empty() ? Result<json, std::string>{json::object()}
                                      : parse_bounded_json(c.payload);
    const json body = parsed ? std::move(*parsed) : json{};
    if (!parsed) {
      reply = {{"ok", false}, {"verb", c.verb}, {"error", parsed.error()}};
    } else if (!body.is_object()) {
      reply = {{"ok", false}, {"verb", c.verb}, {"error", "the body must be a JSON object (or nothing)"}};
    } else {
      const auto answer = run_robot_command(robot, c.verb, body);
      if (answer.status == 200) {
        reply = answer.body;
        reply["verb"] = c.verb;
      } else {
        reply = {{"ok", false}, {"verb", c.verb}, {"error", answer.error}};
      }
      // Echoed only when it is a short scalar (bounded_json.hpp).
      if (body.contains("id") && echoable_id(body["id"])) reply["id"] = body["id"];
    }
    if (!reply.value("ok", false)) counters_.refused_commands.fetch_add(1);
    publish(topic(robot.name(), "reply"), reply.dump(-1, ' ', false, json::error_handler_t::replace), 1, false);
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
    bool synced = false;  // the first poll after a connection starts from the newest row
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
      if (!s.synced || all) {
        std::uint64_t newest = 0;
        r->row_after(0, newest, state);
        s.sequence = std::max(s.sequence, newest);
        s.synced = true;
      }
      r->rows_after(s.sequence, s.sequence, state, rows);
      const auto dump = [](const json& j) { return j.dump(-1, ' ', false, json::error_handler_t::replace); };
      for (const auto& row : rows) publish(topic(r->name(), "telemetry"), dump(telemetry_json(row, state)), 0, false);
      auto body = robot_json(r->snapshot(), r->metrics());
      body["daemon"] = client_id_;  // which daemon owns it (and answers its commands)
      auto key = body;
      key.erase("telemetry");
      key.erase("counters");
      const auto text = dump(key);
      if (all || text != s.state || now - s.at >= kCountersEvery) {
        publish(topic(r->name(), "state"), dump(body), 1, true);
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
