// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/service/classroom_config.hpp"

#include <fmt/format.h>

#include <filesystem>

#include <toml++/toml.h>

#include <array>
#include <cmath>
#include <fstream>
#include <optional>
#include <map>
#include <set>
#include <variant>
#include <sstream>

#include "control/gain_limits.hpp"
#include "protocol/brick_spec.hpp"
#include "protocol/helper_client.hpp"
#include "protocol/rfcomm_link.hpp"
#include "sim/link_latency.hpp"

namespace nxtloop::daemon {
namespace {

class Checker {
 public:
  explicit Checker(std::string path) : path_(std::move(path)) {}
  bool failed() const { return !error_.empty(); }
  const std::string& error() const { return error_; }

  void fail(const toml::node& at, const std::string& message) {
    if (error_.empty()) error_ = fmt::format("{}:{}: {}", path_, at.source().begin.line, message);
  }
  void only(const toml::table& t, std::initializer_list<std::string_view> keys, std::string_view where) {
    const std::set<std::string_view> allowed(keys);
    for (const auto& [k, v] : t) {
      if (!allowed.contains(k.str())) fail(v, fmt::format("unknown key '{}' in {}", k.str(), where));
    }
  }
  void number(const toml::table& t, std::string_view key, double& out, double lo, double hi) {
    const toml::node* n = t.get(key);
    if (n == nullptr) return;
    if (!n->is_integer() && !n->is_floating_point()) return fail(*n, fmt::format("{} must be a number", key));
    const double v = *n->value<double>();
    if (!std::isfinite(v))
      return fail(*n, fmt::format("{} must be a finite number, not {}", key, v));
    if (!(v >= lo && v <= hi))
      return fail(*n, fmt::format("{} must be in [{}, {}], not {}", key, lo, hi, v));
    out = v;
  }
  // A finite number, of an array's element (TOML allows inf and nan literals).
  static std::optional<double> finite(const toml::node& n) {
    const auto v = n.value<double>();
    if (!v || !(n.is_integer() || n.is_floating_point()) || !std::isfinite(*v)) return std::nullopt;
    return v;
  }
  void string(const toml::table& t, std::string_view key, std::string& out) {
    const toml::node* n = t.get(key);
    if (n == nullptr) return;
    if (!n->is_string()) return fail(*n, fmt::format("{} must be a string", key));
    out = *n->value<std::string>();
  }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::string error_;
};

// A value as the file wrote it, for messages.
std::string toml_text(const toml::node& n) {
  std::ostringstream out;
  n.visit([&](const auto& v) { out << v; });
  return out.str();
}

bool split_listen(const std::string& listen, std::string& host, int& port) {
  const auto colon = listen.rfind(':');
  if (colon == std::string::npos || colon == 0) return false;
  host = listen.substr(0, colon);
  if (host.size() > 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  try {
    std::size_t used = 0;
    port = std::stoi(listen.substr(colon + 1), &used);
    return used == listen.size() - colon - 1 && port >= 0 && port < 65536;  // 0: any free port
  } catch (...) {
    return false;
  }
}

}  // namespace

std::string plain_http_warning(const ServerSettings& s) {
  if (is_loopback(s.host) || !s.tls_cert_file.empty() || s.token.empty()) return {};
  return fmt::format("listening on {} without TLS: the token crosses the network in clear text; set tls_cert_file "
                     "and tls_key_file in [server] (README: HTTPS)",
                     s.host);
}

bool is_loopback(const std::string& host) {
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

Result<ClassroomConfig, std::string> load_classroom_config(const std::string& path) {
  std::ifstream f{path};
  if (!f) return fmt::format("{}: cannot read the file", path);
  std::stringstream ss;
  ss << f.rdbuf();
  return parse_classroom_config(ss.str(), path);
}

Result<ClassroomConfig, std::string> parse_classroom_config(const std::string& text, const std::string& path) {
  toml::table root;
  try {
    root = toml::parse(text, path);
  } catch (const toml::parse_error& e) {
    return fmt::format("{}:{}: {}", path, e.source().begin.line, e.description());
  }
  Checker c{path};
  ClassroomConfig cfg;
  c.only(root, {"server", "robot", "mqtt"}, "the file");
  if (const auto* m = root["mqtt"].as_table()) {
    c.only(*m, {"url", "site", "client_id", "username", "password", "ca_file", "cert_file", "key_file", "websocket_url"},
           "[mqtt]");
    auto& q = cfg.mqtt;
    c.string(*m, "url", q.url);
    c.string(*m, "site", q.site);
    c.string(*m, "client_id", q.client_id);
    c.string(*m, "username", q.username);
    c.string(*m, "password", q.password);
    c.string(*m, "ca_file", q.ca_file);
    c.string(*m, "cert_file", q.cert_file);
    c.string(*m, "key_file", q.key_file);
    c.string(*m, "websocket_url", q.websocket_url);
    if (!c.failed()) {
      const toml::node& where = m->get("url") ? *m->get("url") : *m;
      const bool tls = q.url.rfind("mqtts://", 0) == 0;
      const std::string rest = q.url.substr(q.url.find("://") == std::string::npos ? 0 : q.url.find("://") + 3);
      if (q.url.empty()) {
        c.fail(where, "[mqtt] needs url = \"mqtt://HOST:PORT\"");
      } else if (!tls && q.url.rfind("mqtt://", 0) != 0) {
        c.fail(where, fmt::format("url is mqtt://HOST:PORT or mqtts://HOST:PORT, not '{}'", q.url));
      } else if (!split_listen(rest, q.host, q.port)) {
        c.fail(where, fmt::format("url is mqtt://HOST:PORT or mqtts://HOST:PORT, not '{}'", q.url));
      }
      q.tls = tls || !q.ca_file.empty();
    }
    auto topic_word = [](const std::string& w) {
      return !w.empty() && w.find_first_of("/+#") == std::string::npos && w.size() <= 64;
    };
    if (!c.failed() && !topic_word(q.site)) c.fail(*m->get("site"), "site is 1 to 64 characters, without '/', '+' or '#'");
    if (!c.failed() && !q.client_id.empty() && !topic_word(q.client_id)) {
      c.fail(*m->get("client_id"), "client_id is 1 to 64 characters, without '/', '+' or '#'");
    }
    if (!c.failed() && q.cert_file.empty() != q.key_file.empty()) {
      c.fail(*m->get(q.cert_file.empty() ? "key_file" : "cert_file"), "a client certificate needs cert_file and key_file");
    }
  } else if (root.contains("mqtt")) {
    c.fail(*root.get("mqtt"), "mqtt must be a table: [mqtt]");
  }
  if (const auto* s = root["server"].as_table()) {
    c.only(*s,
           {"listen", "token", "log_dir", "helper_file", "max_streams", "tls_cert_file", "tls_key_file", "robot_loop",
            "robot_loop_threads", "phase_budget_us", "max_connections_per_client"},
           "[server]");
    double loop_threads = cfg.server.robot_loop_threads;
    c.number(*s, "robot_loop_threads", loop_threads, 1, 4);
    if (!c.failed() && loop_threads != std::floor(loop_threads)) {
      c.fail(*s->get("robot_loop_threads"), "robot_loop_threads must be a whole number");
    }
    cfg.server.robot_loop_threads = static_cast<unsigned>(loop_threads);
    double budget = cfg.server.phase_budget_us;
    c.number(*s, "phase_budget_us", budget, 0, 100000);
    if (!c.failed() && budget != std::floor(budget)) c.fail(*s->get("phase_budget_us"), "phase_budget_us must be a whole number");
    if (!c.failed() && budget > 0 && budget < 25) {
      c.fail(*s->get("phase_budget_us"), "phase_budget_us is 0 (a thirtieth of the period) or 25 to 100000");
    }
    cfg.server.phase_budget_us = static_cast<unsigned>(budget);
    c.string(*s, "robot_loop", cfg.server.robot_loop);
    if (!c.failed() && cfg.server.robot_loop != "fibers" && cfg.server.robot_loop != "threads") {
      c.fail(*s->get("robot_loop"), fmt::format("robot_loop is \"fibers\" or \"threads\", not '{}'", cfg.server.robot_loop));
    }
    double max_streams = static_cast<double>(cfg.server.max_streams);
    c.number(*s, "max_streams", max_streams, 1, 4096);
    if (!c.failed() && max_streams != std::floor(max_streams)) {
      c.fail(*s->get("max_streams"), "max_streams must be a whole number");
    }
    cfg.server.max_streams = static_cast<std::size_t>(max_streams);
    double per_client = static_cast<double>(cfg.server.max_connections_per_client);
    c.number(*s, "max_connections_per_client", per_client, 1, 1024);
    if (!c.failed() && per_client != std::floor(per_client)) {
      c.fail(*s->get("max_connections_per_client"), "max_connections_per_client must be a whole number");
    }
    cfg.server.max_connections_per_client = static_cast<std::size_t>(per_client);
    c.string(*s, "tls_cert_file", cfg.server.tls_cert_file);
    c.string(*s, "tls_key_file", cfg.server.tls_key_file);
    if (!c.failed() && cfg.server.tls_cert_file.empty() != cfg.server.tls_key_file.empty()) {
      c.fail(*s->get(cfg.server.tls_cert_file.empty() ? "tls_key_file" : "tls_cert_file"),
             "TLS needs both tls_cert_file and tls_key_file");
    }
    c.string(*s, "helper_file", cfg.server.helper_file);
    c.string(*s, "listen", cfg.server.listen);
    c.string(*s, "token", cfg.server.token);
    c.string(*s, "log_dir", cfg.server.log_dir);
    if (!c.failed() && !split_listen(cfg.server.listen, cfg.server.host, cfg.server.port)) {
      c.fail(*s->get("listen"), fmt::format("listen must be HOST:PORT, not '{}'", cfg.server.listen));
    }
    if (!c.failed() && !is_loopback(cfg.server.host) && cfg.server.token.empty()) {
      c.fail(*s->get("listen"), fmt::format("listening on {} (not loopback) needs a token", cfg.server.host));
    }
  } else if (root.contains("server")) {
    c.fail(*root.get("server"), "server must be a table: [server]");
  }
  const toml::node* robots = root.get("robot");
  const toml::array* list = robots ? robots->as_array() : nullptr;
  if (robots != nullptr && (list == nullptr || !list->is_array_of_tables())) {
    c.fail(*robots, "robots are [[robot]] tables");
  }
  std::set<std::string> names;
  std::map<std::string, std::vector<std::string>> robots_on_adapter;
  if (list != nullptr) {
    std::optional<Result<std::vector<std::uint8_t>, std::string>> helper_file;  // read at the first robot that may use it
    for (const auto& node : *list) {
      if (c.failed()) break;
      const auto& t = *node.as_table();
      RobotSettings r;
      r.line = static_cast<int>(t.source().begin.line);
      c.only(t,
             {"name", "brick", "experiment", "target_deg", "waypoints", "rate_hz", "law", "gains",
              "L", "heading_source", "tolerance_m", "kp", "v_max_m_s", "mode", "helper_watchdog_ms", "emu_latency",
              "emu_heading_deg", "seed", "emu_drop_after_telegrams", "emu_fault_gap_s", "controller", "pid", "adapter"},
             "[[robot]]");
      c.string(t, "name", r.name);
      if (!c.failed() && r.name.empty()) c.fail(t, "a robot needs a name");
      if (!c.failed() && (r.name.size() > 32 || r.name.find_first_not_of(
                                                    "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_") !=
                                                    std::string::npos)) {
        c.fail(*t.get("name"), "a name is 1 to 32 letters, digits, - or _");
      }
      if (!c.failed() && r.name == "daemon") c.fail(*t.get("name"), "'daemon' is not a robot name (MQTT's nxtloop/<site>/daemon/...)");
      if (!c.failed() && !names.insert(r.name).second) c.fail(*t.get("name"), fmt::format("duplicate robot name '{}'", r.name));
      c.string(t, "brick", r.brick);
      if (!c.failed()) {
        const toml::node& where = t.get("brick") ? *t.get("brick") : t;
        auto spec = protocol::parse_brick_spec(r.brick);
        if (!spec) c.fail(where, spec.error());
        // The local Bluetooth adapter: `adapter = "hci1"`, or in the brick's spec.
        std::string adapter;
        c.string(t, "adapter", adapter);
        auto* bt = spec ? std::get_if<protocol::BluetoothSpec>(&*spec) : nullptr;
        if (!c.failed() && !adapter.empty()) {
          if (bt == nullptr) {
            c.fail(*t.get("adapter"), "adapter goes with a Bluetooth brick (brick = \"bt:ADDRESS\")");
          } else if (!protocol::valid_bt_adapter(adapter)) {
            c.fail(*t.get("adapter"), "an adapter is hciN or its address, e.g. adapter = \"hci1\"");
          } else {
            auto with = protocol::parse_brick_spec("bt:" + adapter + "/" + bt->address);
            const auto& named = std::get<protocol::BluetoothSpec>(*with).adapter;
            if (!bt->adapter.empty() && bt->adapter != named) {
              c.fail(*t.get("adapter"), fmt::format("adapter \"{}\" and the brick's \"{}\" differ", adapter, bt->adapter));
            } else {
              bt->adapter = named;
              r.brick = protocol::to_string(*spec);
            }
          }
        }
        // One adapter holds 7 connections at most (a piconet). The default adapter (no name)
        // counts as hci0, the one BlueZ picks on most machines.
        if (!c.failed() && bt != nullptr) {
          const std::string key = bt->adapter.empty() ? "hci0" : bt->adapter;
          auto& on = robots_on_adapter[key];
          on.push_back(r.name);
          if (static_cast<int>(on.size()) > protocol::kMaxConnectionsPerAdapter) {
            c.fail(t.get("adapter") ? *t.get("adapter") : where,
                   fmt::format("robot '{}' would be Bluetooth robot number {} on adapter {}{}: one adapter holds at most {} "
                               "connections (a piconet); give it another (adapter = \"hci1\", or brick = "
                               "\"bt:hci1/{}\")",
                               r.name, on.size(), key, bt->adapter.empty() ? " (the default)" : "",
                               protocol::kMaxConnectionsPerAdapter, bt->address));
          }
        }
      }
      std::string experiment = "idle";
      c.string(t, "experiment", experiment);
      if (!c.failed()) {
        if (experiment == "idle") {
          r.experiment = RobotExperiment::Idle;
        } else if (experiment == "orientation") {
          r.experiment = RobotExperiment::Orientation;
        } else if (experiment == "path") {
          r.experiment = RobotExperiment::Path;
        } else {
          c.fail(*t.get("experiment"), "experiment is orientation, path or idle");
        }
      }
      auto& e = r.config;
      e.kind = r.experiment == RobotExperiment::Path ? ExperimentKind::Path : ExperimentKind::Orientation;
      e.rate_auto = true;  // rate_hz = "auto", the default: the highest rate the link sustains
      e.max_cycles = 0;
      e.record_lateness = false;  // the service's histogram is in /metrics; memory stays flat
      e.max_duration_s = r.experiment == RobotExperiment::Path ? 120 : 0;
      c.number(t, "target_deg", e.target_deg, 0, 360);
      if (const toml::node* n = t.get("rate_hz"); n != nullptr && !c.failed()) {
        const auto v = Checker::finite(*n);
        if (n->is_string() && *n->value<std::string>() == "auto") {
          e.rate_auto = true;
        } else if (v && *v > 0 && *v <= 200) {
          e.rate_auto = false;
          e.rate_hz = *v;
        } else {
          const bool number = n->is_integer() || n->is_floating_point();
          c.fail(*n, number ? fmt::format("rate_hz must be in (0, 200] Hz, or \"auto\", not {}",
                                          toml_text(*n))
                            : fmt::format(
                                  "rate_hz must be \"auto\" or a number of Hz in (0, 200], not {}",
                                  n->is_string() ? "\"" + *n->value<std::string>() + "\""
                                                 : toml_text(*n)));
        }
      }
      std::string law = "compensated";
      c.string(t, "law", law);
      if (!c.failed()) {
        if (auto l = parse_control_law(law)) {
          e.law = *l;
        } else {
          c.fail(*t.get("law"),
                 fmt::format("law is \"paper\" or \"compensated\", not \"{}\"", law));
        }
      }
      std::string mode = "auto";
      c.string(t, "mode", mode);
      if (!c.failed()) {
        if (auto m = parse_link_mode(mode)) {
          e.mode = *m;
        } else {
          c.fail(*t.get("mode"), fmt::format("mode is \"auto\", \"direct\" or \"helper\", not \"{}\"", mode));
        }
      }
      c.number(t, "helper_watchdog_ms", e.helper_watchdog_ms, 50, 10000);
      if (!c.failed() && e.mode != LinkMode::Direct) {
        // The helper's file, read once for the daemon (each robot keeps its own copy to upload).
        if (!helper_file) helper_file = protocol::load_helper_file(cfg.server.helper_file);
        const auto& rxe = *helper_file;
        if (rxe) {
          e.helper_rxe = *rxe;
        } else if (e.mode == LinkMode::Helper || !cfg.server.helper_file.empty()) {
          c.fail(t.get("mode") ? *t.get("mode") : t, "mode \"helper\": " + rxe.error());
        } else {
          e.helper_unavailable = rxe.error();
        }
      }
      if (const toml::node* w = t.get("waypoints")) {
        const auto* arr = w->as_array();
        e.waypoints.clear();
        if (arr == nullptr || arr->empty()) c.fail(*w, "waypoints are [[x, y], ...] in metres");
        for (std::size_t i = 0; arr && i < arr->size() && !c.failed(); ++i) {
          const auto* p = (*arr)[i].as_array();
          const auto x = p && p->size() == 2 ? Checker::finite((*p)[0]) : std::nullopt;
          const auto y = p && p->size() == 2 ? Checker::finite((*p)[1]) : std::nullopt;
          if (!x || !y) {
            const bool numbers =
                p && p->size() == 2 && (*p)[0].value<double>() && (*p)[1].value<double>();
            c.fail((*arr)[i], numbers ? "a waypoint's x and y must be finite numbers"
                                      : "a waypoint is [x, y] in metres");
            break;
          }
          if (std::abs(*x) > 100 || std::abs(*y) > 100) {
            c.fail((*arr)[i], "waypoints are within 100 m");
            break;
          }
          e.waypoints.emplace_back(*x, *y);
        }
      }
      if (const toml::node* g = t.get("gains")) {
        const auto* arr = g->as_array();
        if (arr == nullptr || arr->size() != 3 || !Checker::finite((*arr)[0]) ||
            !Checker::finite((*arr)[1]) || !Checker::finite((*arr)[2])) {
          c.fail(*g, "gains are [Ge, Gr, Gu], three finite numbers");
        } else {
          auto& f = r.experiment == RobotExperiment::Path ? e.path.fuzzy : e.orientation.fuzzy;
          f.Ge = *Checker::finite((*arr)[0]), f.Gr = *Checker::finite((*arr)[1]),
          f.Gu = *Checker::finite((*arr)[2]);
          e.gains_given = true;
          // In the law's units (law = ... is read above): control/gain_limits.hpp's ranges.
          const auto unit = e.law == ControlLaw::Compensated ? control::RateUnit::PerSecond
                                                             : control::RateUnit::PerSample;
          if (auto why = control::check_fuzzy_gains(unit, f.Ge, f.Gr, f.Gu)) c.fail(*g, "gains: " + *why);
        }
      }
      // The controller: fuzzy-pd, pid (pid = [KP, KI, KD]) or a fuzzy system's file, its
      // path relative to this configuration's folder.
      std::string controller = "fuzzy-pd";
      c.string(t, "controller", controller);
      std::optional<std::array<double, 3>> pid_gains;
      if (const toml::node* g = t.get("pid"); g != nullptr && !c.failed()) {
        const auto* arr = g->as_array();
        if (arr == nullptr || arr->size() != 3 || !Checker::finite((*arr)[0]) || !Checker::finite((*arr)[1]) ||
            !Checker::finite((*arr)[2])) {
          c.fail(*g, "pid is [KP, KI, KD], three finite numbers");
        } else if (controller != "pid") {
          c.fail(*g, "pid goes with controller = \"pid\"");
        } else if (auto why = control::check_pid_gains(*Checker::finite((*arr)[0]), *Checker::finite((*arr)[1]),
                                                       *Checker::finite((*arr)[2]))) {
          c.fail(*g, "pid: " + *why);
        } else {
          pid_gains = std::array<double, 3>{*Checker::finite((*arr)[0]), *Checker::finite((*arr)[1]),
                                            *Checker::finite((*arr)[2])};
        }
      }
      if (!c.failed()) {
        std::string spec = controller;
        if (spec != "fuzzy-pd" && spec != "pid" && !std::filesystem::path{spec}.is_absolute()) {
          spec = (std::filesystem::path{path}.parent_path() / spec).lexically_normal().string();
        }
        auto choice = choose_controller(spec, pid_gains);
        if (choice) {
          e.controller = std::move(*choice);
        } else {
          c.fail(t.get("controller") ? *t.get("controller") : t, "controller: " + choice.error());
        }
      }
      double L = 0;
      c.number(t, "L", L, 1e-6, 1e6);
      if (L > 0) e.path.fuzzy.L = e.path.fuzzy.H = e.orientation.fuzzy.L = e.orientation.fuzzy.H = L;
      std::string source = "odometry";
      c.string(t, "heading_source", source);
      if (!c.failed()) {
        if (auto h = parse_heading_source(source)) {
          e.heading_source = *h;
        } else {
          c.fail(*t.get("heading_source"), "heading_source is odometry, compass or fused");
        }
      }
      c.number(t, "tolerance_m", e.path.tolerance_m, 0.001, 1);
      c.number(t, "kp", e.path.kp, 0, 100);
      c.number(t, "v_max_m_s", e.path.v_max_m_s, 0, 2);
      c.string(t, "emu_latency", r.emu_latency);
      c.number(t, "emu_heading_deg", r.emu_heading_deg, 0, 360);
      double seed = 1;
      c.number(t, "seed", seed, 0, 1e15);
      r.seed = static_cast<std::uint64_t>(seed);
      double drop = 0;
      c.number(t, "emu_drop_after_telegrams", drop, 0, 1e12);
      r.emu_drop_after_telegrams = static_cast<std::uint64_t>(drop);
      c.number(t, "emu_fault_gap_s", r.emu_fault_gap_s, 0, 1e6);
      if (!c.failed() && r.emu_fault_gap_s > 0 && r.emu_fault_gap_s < 1) {
        c.fail(*t.get("emu_fault_gap_s"), "emu_fault_gap_s is 0 (no campaign) or at least 1 s");
      }
      if (!c.failed()) {
        if (auto l = sim::parse_link_latency(r.emu_latency); !l) c.fail(*t.get("emu_latency"), l.error());
      }
      cfg.robots.push_back(std::move(r));
    }
  }
  if (c.failed()) return c.error();
  if (cfg.robots.empty()) return fmt::format("{}:1: no [[robot]] tables: a classroom needs at least one robot", path);
  return cfg;
}

}  // namespace nxtloop::daemon
