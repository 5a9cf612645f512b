// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/service/http_api.hpp"

#include "daemon/cli/fuzzy_commands.hpp"
#include "daemon/service/bounded_json.hpp"
#include "daemon/service/http_server.hpp"
#include "daemon/service/robot_commands.hpp"
#include "daemon/service/robot_json.hpp"

#include <fmt/format.h>
#include <httplib.h>

#include <array>
#include <cmath>
#include <map>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <regex>
#include <fstream>
#include <sstream>
#include <nlohmann/json.hpp>

namespace nxtloop::daemon {

using nlohmann::json;

namespace {

// One series of a lateness histogram (buckets of protocol::kLatenessBucketsMs, then +Inf) in
// Prometheus's text: cumulative _bucket lines, _sum, _count. `labels` is "" or `robot="a",`.
// `per_bucket`: the counts (plain or atomic) of each bucket.
template <typename Counts>
void append_lateness_histogram(std::string& out, std::string_view name, std::string_view labels, const Counts& per_bucket,
                               double sum_ms) {
  std::uint64_t cumulative = 0;
  for (std::size_t b = 0; b < std::size(per_bucket); ++b) {
    cumulative += static_cast<std::uint64_t>(per_bucket[b]);
    const std::string le = b < protocol::kLatenessBucketsMs.size() ? fmt::format("{}", protocol::kLatenessBucketsMs[b]) : "+Inf";
    out += fmt::format("nxtloop_{}_bucket{{{}le=\"{}\"}} {}\n", name, labels, le, cumulative);
  }
  const std::string_view plain = labels.empty() ? labels : labels.substr(0, labels.size() - 1);  // without its comma
  const auto braces = [&](std::string_view l) { return l.empty() ? std::string{} : fmt::format("{{{}}}", l); };
  out += fmt::format("nxtloop_{}_sum{} {}\n", name, braces(plain), sum_ms);
  out += fmt::format("nxtloop_{}_count{} {}\n", name, braces(plain), cumulative);
}

// {"error": message}, with the invalid UTF-8 the message may quote (a parse error's token) replaced.
std::string error_json(const std::string& message) {
  return json{{"error", message}}.dump(-1, ' ', false, json::error_handler_t::replace) + "\n";
}

void error(httplib::Response& res, int status, const std::string& message) {
  res.status = status;
  res.set_content(error_json(message), "application/json");
}

void ok(httplib::Response& res, const json& body = {{"ok", true}}) {
  res.set_content(body.dump() + "\n", "application/json");
}

// The request body as a JSON object (bounded: daemon/service/bounded_json.hpp), or why not.
Result<json, std::string> object_body(std::string_view text) {
  auto body = parse_bounded_json(text);
  if (!body) return body.error();
  if (!body->is_object()) return std::string{"the body must be a JSON object"};
  return std::move(*body);
}

// The dashboard's own files, read once at start (a few hundred KB): /static/ serves these
// and nothing else, whole (never a range), by exact name.
struct StaticFile {
  std::string bytes;
  const char* type;
};
std::map<std::string, StaticFile> load_dashboard(const std::string& dir) {
  static const std::pair<const char*, const char*> kTypes[] = {
      {".html", "text/html; charset=utf-8"}, {".js", "text/javascript; charset=utf-8"},
      {".css", "text/css; charset=utf-8"},   {".json", "application/json"},
      {".png", "image/png"},                 {".svg", "image/svg+xml"},
      {".map", "application/json"},          {".txt", "text/plain; charset=utf-8"}};
  std::map<std::string, StaticFile> files;
  std::error_code ec;
  for (auto it = std::filesystem::recursive_directory_iterator{dir, ec};
       !ec && it != std::filesystem::recursive_directory_iterator{}; it.increment(ec)) {
    if (!it->is_regular_file(ec) || it->file_size(ec) > (8u << 20)) continue;
    const auto ext = it->path().extension().string();
    const char* type = nullptr;
    for (const auto& [e, t] : kTypes) {
      if (ext == e) type = t;
    }
    if (type == nullptr) continue;
    std::ifstream in{it->path(), std::ios::binary};
    std::stringstream bytes;
    bytes << in.rdbuf();
    files.emplace("/" + std::filesystem::relative(it->path(), dir, ec).generic_string(), StaticFile{bytes.str(), type});
  }
  return files;
}

// The methods a path of the API takes, or nullptr for a path that is not the API's.
const char* allowed_methods(const std::string& path) {
  static const std::regex gets{R"(/api/robots(/[^/]+)?|/api/robots/[^/]+/surface\.png|/api/config|/metrics|/)"};
  static const std::regex streams{R"(/api/robots/[^/]+/telemetry|/api/telemetry)"};
  static const std::regex posts{R"(/api/robots/[^/]+/(start|stop|setpoint|gains|controller))"};
  if (std::regex_match(path, gets)) return "GET, HEAD";
  if (std::regex_match(path, streams)) return "GET";
  if (std::regex_match(path, posts)) return "POST";
  return nullptr;
}

}  // namespace

std::string dashboard_dir() {
  if (const char* env = std::getenv("NXTLOOP_DASHBOARD")) return env;
  if (std::filesystem::exists(NXTLOOP_INSTALLED_DASHBOARD "/index.html")) return NXTLOOP_INSTALLED_DASHBOARD;
  return NXTLOOP_BUILD_DASHBOARD;
}

bool constant_time_equal(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (std::size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ b[i]);
  return diff == 0;
}

// The robot a path names, or a 404 answered.
ClassroomRobot* HttpApi::robot_or_404(const httplib::Request& req, httplib::Response& res) {
  auto* r = find(req.matches[1]);
  if (r == nullptr) error(res, 404, fmt::format("no robot named '{}'", std::string{req.matches[1]}));
  return r;
}

// Each row of a robot as an SSE event, serialised once whatever the number of streams that
// send it (256 streams of a 100 Hz robot would otherwise each serialise 100 rows a second).
struct EventCache {
  struct Slot {
    std::uint64_t sequence = 0;
    std::string plain, named;  // the event's JSON, without and with "robot"
  };
  std::mutex mutex;
  std::array<Slot, ClassroomRobot::kRecentRows> slots;
  // The event "data: {...}\n\n" of row number `sequence`.
  void append(std::string& out, std::uint64_t sequence, const TelemetryRow& row, RobotState state, const std::string& robot,
              bool named) {
    std::lock_guard lock{mutex};
    auto& slot = slots[sequence % slots.size()];
    if (slot.sequence != sequence || slot.plain.empty()) {
      auto j = telemetry_json(row, state);
      slot.plain = j.dump(-1, ' ', false, json::error_handler_t::replace);
      j["robot"] = robot;
      slot.named = j.dump(-1, ' ', false, json::error_handler_t::replace);
      slot.sequence = sequence;
    }
    out += "data: ";
    out += named ? slot.named : slot.plain;
    out += "\n\n";
  }
};

namespace {

// Server-Sent Events of one robot (GET /api/robots/NAME/telemetry) or of every robot
// (GET /api/telemetry, each event with "robot": a page needs one connection, not one a
// robot, which a browser's six a host would stall).
class TelemetryStream final : public EventStream {
 public:
  TelemetryStream(std::vector<ClassroomRobot*> robots, std::vector<EventCache*> caches, bool named)
      : robots_(std::move(robots)), caches_(std::move(caches)), seen_(robots_.size(), 0), named_(named),
        last_(std::chrono::steady_clock::now()) {
    for (auto* r : robots_) r->add_viewer();  // the robots' rows come as often as the stream takes them
    // From now on: no backlog.
    for (std::size_t i = 0; i < robots_.size(); ++i) {
      RobotState state{};
      robots_[i]->row_after(0, seen_[i], state);
    }
  }
  ~TelemetryStream() override {
    for (auto* r : robots_) r->remove_viewer();
  }
  bool poll(std::string& out) override {
    const auto now = std::chrono::steady_clock::now();
    bool any = false;
    for (std::size_t i = 0; i < robots_.size(); ++i) {
      RobotState state{};
      // Every sample since the last poll, in order; row k's number follows from the first's.
      const std::uint64_t after = seen_[i];
      const std::uint64_t lost = robots_[i]->rows_after(after, seen_[i], state, rows_);
      for (std::size_t k = 0; k < rows_.size(); ++k) {
        caches_[i]->append(out, after + 1 + lost + k, rows_[k], state, robots_[i]->name(), named_);
        any = true;
      }
    }
    if (any) {
      last_ = now;
    } else if (now - last_ >= std::chrono::seconds{1}) {
      out += ": waiting\n\n";
      last_ = now;
    }
    return true;
  }

 private:
  std::vector<ClassroomRobot*> robots_;
  std::vector<EventCache*> caches_;
  std::vector<std::uint64_t> seen_;
  bool named_;
  std::vector<TelemetryRow> rows_;
  std::chrono::steady_clock::time_point last_;
};

}  // namespace

void HttpApi::set_broker(std::string site, std::string websocket_url, std::string daemon) {
  broker_site_ = std::move(site);
  broker_websocket_ = std::move(websocket_url);
  broker_daemon_ = std::move(daemon);
}

bool HttpApi::authorised(const std::string& authorization) const {
  return settings_.token.empty() || constant_time_equal(authorization, "Bearer " + settings_.token);
}

StreamOpening HttpApi::open_stream(const RequestHead& head) {
  static const std::regex stream_path{R"(/api/robots/([^/]+)/telemetry)"};
  std::smatch m;
  StreamOpening o;
  const bool every_robot = head.path == "/api/telemetry";
  if (head.method != "GET" || (!every_robot && !std::regex_match(head.path, m, stream_path))) return o;  // routed as usual
  if (!authorised(head.header("authorization"))) {
    o.status = 401;
    o.error_body = error_json(kNeedsToken);
    return o;
  }
  if (every_robot) {
    std::vector<ClassroomRobot*> all;
    std::vector<EventCache*> caches;
    for (std::size_t i = 0; i < robots_.size(); ++i) all.push_back(robots_[i].get()), caches.push_back(caches_[i].get());
    o.status = 200;
    o.stream = std::make_unique<TelemetryStream>(std::move(all), std::move(caches), true);
    return o;
  }
  auto* r = find(m[1]);
  if (r == nullptr) {
    o.status = 404;
    o.error_body = error_json(fmt::format("no robot named '{}'", std::string{m[1]}));
    return o;
  }
  o.status = 200;
  EventCache* cache = nullptr;
  for (std::size_t i = 0; i < robots_.size(); ++i) {
    if (robots_[i].get() == r) cache = caches_[i].get();
  }
  o.stream = std::make_unique<TelemetryStream>(std::vector<ClassroomRobot*>{r}, std::vector<EventCache*>{cache}, false);
  return o;
}

HttpApi::HttpApi(const ServerSettings& settings, std::vector<std::unique_ptr<ClassroomRobot>>& robots)
    : settings_(settings), robots_(robots), router_(std::make_unique<HttpRouter>()) {
  for (std::size_t i = 0; i < robots_.size(); ++i) caches_.push_back(std::make_unique<EventCache>());
  HttpServerOptions options;
  options.max_streams = settings.max_streams;
  options.max_connections_per_client = settings.max_connections_per_client;
  options.tls_cert_file = settings.tls_cert_file;
  options.tls_key_file = settings.tls_key_file;
  HttpHooks hooks;
  hooks.open_stream = [this](const RequestHead& head) { return open_stream(head); };
  hooks.authorised = [this](const RequestHead& head) { return authorised(head.header("authorization")); };
  hooks.control = [this](const RequestHead& head, std::string_view body, Respond respond) {
    return handle_control(head, body, std::move(respond));
  };
  // A controller's check (up to its budget, control/fuzzylite_controller.hpp) and a
  // surface's drawing (a Python process) on a worker of their own.
  hooks.slow = [](const RequestHead& head) {
    return head.path.ends_with("/controller") || head.path.ends_with("/surface.png");
  };
  hooks.tick = [this] { expire_stops(); };
  server_ = std::make_unique<HttpServer>(*router_, options, std::move(hooks));
  auto& s = *router_;
  s.set_payload_max_length(16 * 1024);
  s.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
    // The page and its scripts hold no data, nor does /api/config (where the broker is):
    // they load without the token, the API asks for it.
    const bool page = req.path == "/" || req.path.rfind("/static/", 0) == 0 || req.path == "/api/config";
    if (settings_.token.empty() || page) return httplib::Server::HandlerResponse::Unhandled;
    if (!authorised(req.get_header_value("Authorization"))) {
      error(res, 401, kNeedsToken);
      return httplib::Server::HandlerResponse::Handled;
    }
    return httplib::Server::HandlerResponse::Unhandled;
  });

  const std::string dir = dashboard_dir();
  auto files = std::make_shared<const std::map<std::string, StaticFile>>(load_dashboard(dir));
  s.Get(R"(/static/(.+))", [files](const httplib::Request& req, httplib::Response& res) {
    const auto f = files->find("/" + std::string{req.matches[1]});
    if (f == files->end()) return error(res, 404, "no such file");
    res.set_content(f->second.bytes, f->second.type);
  });
  s.Get("/", [files, dir](const httplib::Request&, httplib::Response& res) {
    const auto f = files->find("/index.html");
    if (f == files->end()) return error(res, 500, "the dashboard is not installed (" + dir + ")");
    res.set_content(f->second.bytes, f->second.type);
  });

  // What the dashboard reads first: whether to read the class from a broker.
  s.Get("/api/config", [this](const httplib::Request&, httplib::Response& res) {
    ok(res, {{"mqtt", broker_site_.empty() ? json(nullptr)
                                           : json{{"site", broker_site_}, {"websocket_url", broker_websocket_},
                                                  {"daemon", broker_daemon_}}}});
  });
  s.Get("/api/robots", [this](const httplib::Request&, httplib::Response& res) {
    json all = json::array();
    for (auto& r : robots_) r->note_polled(), all.push_back(robot_json(r->snapshot(), r->metrics()));
    ok(res, all);
  });
  s.Get(R"(/api/robots/([^/]+))", [this](const httplib::Request& req, httplib::Response& res) {
    auto* r = robot_or_404(req, res);
    if (!r) return;
    r->note_polled();
    auto body = robot_json(r->snapshot(), r->metrics());
    if (r->fault_campaign() != nullptr) body["emu_faults"] = campaign_json(*r);
    ok(res, body);
  });
  // The robot's controller surface (nxtloop surface, 41 x 41 points), drawn once for each
  // controller and kept in LOG_DIR/.surfaces.
  s.Get(R"(/api/robots/([^/]+)/surface\.png)", [this](const httplib::Request& req, httplib::Response& res) {
    auto* r = robot_or_404(req, res);
    if (!r) return;
    const auto snap = r->snapshot();
    const auto& cfg = snap.settings.config;
    const auto kind = snap.experiment == std::string{"path"} ? ExperimentKind::Path : ExperimentKind::Orientation;
    const auto fuzzy = law_fuzzy_params(cfg, kind);
    const auto& c = cfg.controller;
    const auto dir = std::filesystem::path{settings_.log_dir} / ".surfaces";
    const auto png = dir / fmt::format("{}-{}.png", snap.name, surface_key(snap));
    std::lock_guard lock{surface_mutex_};
    std::error_code ec;
    if (!std::filesystem::exists(png, ec)) {
      std::filesystem::create_directories(dir, ec);
      SurfaceOptions o;
      o.points = 41;
      o.csv = (dir / (png.stem().string() + ".csv")).string();
      o.plot = png.string();
      std::FILE* quiet = std::fopen("/dev/null", "w");
      const int status = run_controller_surface(c, fuzzy, control::FuzzyPdMethod::ClosedForm, o, quiet, quiet);
      if (quiet) std::fclose(quiet);
      std::filesystem::remove(o.csv, ec);
      if (status != 0) return error(res, 500, "the surface could not be drawn: is python3-matplotlib installed? (scripts/setup)");
    }
    std::ifstream in{png, std::ios::binary};
    std::stringstream bytes;
    bytes << in.rdbuf();
    res.set_header("Cache-Control", "no-cache");
    res.set_content(bytes.str(), "image/png");
  });
  // The commands: the same code (robot_commands.hpp) answers them through MQTT.
  s.Post(R"(/api/robots/([^/]+)/(start|stop|setpoint|gains|controller))",
         [this](const httplib::Request& req, httplib::Response& res) {
           auto* r = robot_or_404(req, res);
           if (!r) return;
           const std::string verb = req.matches[2];
           json body = json::object();
           if (verb != "start" && verb != "stop") {
             auto parsed = object_body(req.body);
             if (!parsed) return error(res, 400, parsed.error());
             body = std::move(*parsed);
           }
           const auto answer = run_robot_command(*r, verb, body);
           if (answer.status != 200) return error(res, answer.status, answer.error);
           ok(res, answer.body);
         });
  s.Get("/metrics", [this](const httplib::Request&, httplib::Response& res) {
    std::string out;
    auto family = [&](const char* name, const char* type, const char* help) {
      out += fmt::format("# HELP nxtloop_{} {}\n# TYPE nxtloop_{} {}\n", name, help, name, type);
    };
    family("cycles_total", "counter", "Control cycles run.");
    for (auto& r : robots_) out += fmt::format("nxtloop_cycles_total{{robot=\"{}\"}} {}\n", r->name(), r->metrics().cycles.load());
    family("late_cycles_total", "counter", "Cycles that started over a tenth of a period late.");
    for (auto& r : robots_) out += fmt::format("nxtloop_late_cycles_total{{robot=\"{}\"}} {}\n", r->name(), r->metrics().late_cycles.load());
    family("skipped_deadlines_total", "counter", "Deadlines skipped by cycles that started over a period late.");
    for (auto& r : robots_) out += fmt::format("nxtloop_skipped_deadlines_total{{robot=\"{}\"}} {}\n", r->name(), r->metrics().skipped_deadlines.load());
    family("stale_samples_total", "counter", "Cycles that used the previous compass reading.");
    for (auto& r : robots_) out += fmt::format("nxtloop_stale_samples_total{{robot=\"{}\"}} {}\n", r->name(), r->metrics().stale_samples.load());
    family("replies_total", "counter", "Replies received from the brick.");
    for (auto& r : robots_) out += fmt::format("nxtloop_replies_total{{robot=\"{}\"}} {}\n", r->name(), r->metrics().replies.load());
    family("lost_replies_total", "counter", "Replies lost or garbled; each cost its cycle.");
    for (auto& r : robots_) out += fmt::format("nxtloop_lost_replies_total{{robot=\"{}\"}} {}\n", r->name(), r->metrics().lost_replies.load());
    family("faulted_runs_total", "counter", "Runs that failed while the brick answered (then tried again).");
    for (auto& r : robots_) out += fmt::format("nxtloop_faulted_runs_total{{robot=\"{}\"}} {}\n", r->name(), r->metrics().faulted_runs.load());
    family("refused_outputs_total", "counter", "Controller commands that were not a motor power (the run faulted, motors stopped).");
    for (auto& r : robots_) out += fmt::format("nxtloop_refused_outputs_total{{robot=\"{}\"}} {}\n", r->name(), r->metrics().refused_outputs.load());
    family("link_errors_total", "counter", "Failed connections and runs ended by the link.");
    for (auto& r : robots_) out += fmt::format("nxtloop_link_errors_total{{robot=\"{}\"}} {}\n", r->name(), r->metrics().link_errors.load());
    family("reconnects_total", "counter", "Links opened again after being lost.");
    for (auto& r : robots_) out += fmt::format("nxtloop_reconnects_total{{robot=\"{}\"}} {}\n", r->name(), r->metrics().reconnects.load());
    family("csv_errors_total", "counter", "Times the telemetry CSV stopped being written (full disk, log_dir gone).");
    for (auto& r : robots_) out += fmt::format("nxtloop_csv_errors_total{{robot=\"{}\"}} {}\n", r->name(), r->metrics().csv_errors.load());
    family("csv_rows_lost_total", "counter", "Telemetry rows that never reached the CSV.");
    for (auto& r : robots_) out += fmt::format("nxtloop_csv_rows_lost_total{{robot=\"{}\"}} {}\n", r->name(), r->metrics().csv_rows_lost.load());
    family("csv_ok", "gauge", "1 while the telemetry CSV is being written, 0 while it is stopped.");
    for (auto& r : robots_) out += fmt::format("nxtloop_csv_ok{{robot=\"{}\"}} {}\n", r->name(), r->metrics().csv_ok.load() ? 1 : 0);
    family("cycle_lateness_ms", "histogram", "How late cycles started, in milliseconds.");
    for (auto& r : robots_) {
      append_lateness_histogram(out, "cycle_lateness_ms", fmt::format("robot=\"{}\",", r->name()), r->metrics().buckets,
                                r->metrics().lateness_sum_ms.load());
    }
    if (runtime_ != nullptr) {
      // What the robots' shared threads cost in wake-ups (bench/README.md: divided by the
      // cycles, the service's wake-ups a robot cycle).
      const auto loop = runtime_->stats();
      family("fiber_loop_wakeups_total", "counter", "Wake-ups of the fiber loops that run the robots' cycles.");
      out += fmt::format("nxtloop_fiber_loop_wakeups_total {}\n", loop.wakeups);
      family("fiber_loop_fibers", "gauge", "Robots' runs on the fiber loops now.");
      out += fmt::format("nxtloop_fiber_loop_fibers {}\n", loop.fibers);
      family("fiber_loop_timer_lateness_ms", "histogram",
             "How late the fiber loops' thread woke past the instant it slept to, in milliseconds (the bare timer).");
      append_lateness_histogram(out, "fiber_loop_timer_lateness_ms", "", loop.timer_lateness,
                                1e-6 * static_cast<double>(loop.timer_lateness_sum_ns));
      family("telemetry_drain_wakeups_total", "counter", "Wake-ups of the thread that writes every robot's telemetry.");
      out += fmt::format("nxtloop_telemetry_drain_wakeups_total {}\n", runtime_->drain.wakeups());
    }
    res.set_content(out, "text/plain; version=0.0.4");
  });
  s.set_error_handler([](const httplib::Request& req, httplib::Response& res) {
    if (!res.body.empty()) return;
    if (res.status == 404) {
      // A known path asked with the wrong method: 405 and the methods it takes.
      if (const char* allow = allowed_methods(req.path)) {
        res.set_header("Allow", allow);
        return error(res, 405, fmt::format("{} takes {}, not {}", req.path, allow, req.method));
      }
      return error(res, 404, "no such endpoint");
    }
    if (res.status == 413) return error(res, 413, "request body over 16 KiB");
    if (res.status >= 400) error(res, res.status, res.status < 500 ? "a malformed request" : "the server failed");
  });
}

HttpApi::~HttpApi() { stop(); }

bool HttpApi::handle_control(const RequestHead& head, std::string_view body, std::function<void(int, std::string)> respond) {
  static const std::regex control{R"(/api/robots/([^/]+)/(start|stop|setpoint|gains))"};
  std::smatch m;
  if (head.method != "POST" || !std::regex_match(head.path, m, control)) return false;
  if (!authorised(head.header("authorization"))) {
    respond(401, error_json(kNeedsToken));
    return true;
  }
  auto* r = find(m[1]);
  if (r == nullptr) {
    respond(404, error_json(fmt::format("no robot named '{}'", std::string{m[1]})));
    return true;
  }
  const std::string verb = m[2];
  if (verb == "stop") {
    {
      std::lock_guard lock{stops_mutex_};
      pending_stops_.push_back({r, respond, std::chrono::steady_clock::now() + kStopAnswerBound});
    }
    // `respond` may run after the server has gone (it then does nothing: HttpServer's poster).
    r->stop_then([respond](ClassroomRobot::Stopped stopped) { respond(200, stop_answer(stopped).dump() + "\n"); });
    return true;
  }
  json parsed = json::object();
  if (verb != "start") {
    auto b = object_body(body);
    if (!b) {
      respond(400, error_json(b.error()));
      return true;
    }
    parsed = std::move(*b);
  }
  const auto answer = run_robot_command(*r, verb, parsed);
  respond(answer.status, answer.status == 200 ? answer.body.dump() + "\n" : error_json(answer.error));
  return true;
}

// Stops whose run has not ended within kStopAnswerBound are answered with the state then
// (a robot that does not answer shows it in "state" and "last_error"); a second answer to one
// already given is dropped by the server.
void HttpApi::expire_stops() {
  const auto now = std::chrono::steady_clock::now();
  std::vector<PendingStop> due;
  {
    std::lock_guard lock{stops_mutex_};
    const auto split = std::partition(pending_stops_.begin(), pending_stops_.end(),
                                      [&](const PendingStop& p) { return p.deadline > now; });
    due.assign(std::make_move_iterator(split), std::make_move_iterator(pending_stops_.end()));
    pending_stops_.erase(split, pending_stops_.end());
  }
  for (auto& p : due) p.respond(200, stop_answer(p.robot->snapshot_stopped()).dump() + "\n");
}

ClassroomRobot* HttpApi::find(const std::string& name) {
  for (auto& r : robots_) {
    if (r->name() == name) return r.get();
  }
  return nullptr;
}

Result<int, std::string> HttpApi::bind(const std::string& host, int port) { return server_->bind(host, port); }

const HttpCounters& HttpApi::counters() const { return server_->counters(); }

void HttpApi::serve() { server_->serve(); }

bool HttpApi::quiesce(std::chrono::milliseconds bound) { return server_->quiesce(bound); }

void HttpApi::stop() {
  if (server_) server_->stop();
}

}  // namespace nxtloop::daemon
