// SPDX-License-Identifier: GPL-3.0-or-later
// Daemons joined through a real broker (Debian's mosquitto, started here on loopback): two
// nxtloopd with two emulated robots each; a command through the broker reaches its robot and
// only it, a bad one gets its error on the reply topic; a broker restart changes nothing for
// the robots and their states come back; a killed daemon's last will says offline.
#include <gtest/gtest.h>
#include <httplib.h>
#include <mosquitto.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <fmt/format.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>
#include <vector>

#include "tests/support/child_process.hpp"
#include "tests/support/headless_chromium.hpp"

namespace nxtloop::daemon {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;
using testing::ChildProcess;

constexpr const char* kBroker = "/usr/sbin/mosquitto";

int free_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t n = sizeof a;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &n);
  ::close(fd);
  return ntohs(a.sin_port);
}

template <class Pred>
bool eventually(Pred p, std::chrono::milliseconds limit) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < end) {
    if (p()) return true;
    std::this_thread::sleep_for(50ms);
  }
  return false;
}

// A subscriber to nxtloop/<site>/#, keeping every topic's last message and every reply.
class Listener {
 public:
  Listener(int port, const std::string& site, const std::string& user = "", const std::string& password = "")
      : site_(site) {
    mosquitto_lib_init();
    m_ = mosquitto_new(nullptr, true, this);
    if (!user.empty()) mosquitto_username_pw_set(m_, user.c_str(), password.c_str());
    mosquitto_message_callback_set(m_, [](mosquitto*, void* self, const mosquitto_message* msg) {
      auto* l = static_cast<Listener*>(self);
      std::lock_guard lock{l->mutex_};
      const std::string payload{static_cast<const char*>(msg->payload), static_cast<std::size_t>(msg->payloadlen)};
      l->last_[msg->topic] = payload;
      if (std::string{msg->topic}.ends_with("/a1/telemetry")) {
        l->a1_cycles_.push_back(json::parse(payload, nullptr, false).value("cycle", std::uint64_t{0}));
      }
      if (std::string{msg->topic}.ends_with("/reply")) l->replies_.push_back({msg->topic, payload});
    });
    mosquitto_connect_callback_set(m_, [](mosquitto* m, void* self, int rc) {
      auto* l = static_cast<Listener*>(self);
      l->accepted_ = rc == 0;
      mosquitto_subscribe(m, nullptr, ("nxtloop/" + l->site_ + "/#").c_str(), 1);
    });
    connected_ = mosquitto_connect(m_, "127.0.0.1", port, 10) == MOSQ_ERR_SUCCESS;
    mosquitto_loop_start(m_);
  }
  ~Listener() {
    mosquitto_disconnect(m_);
    mosquitto_loop_stop(m_, true);
    mosquitto_destroy(m_);
  }
  bool connected() const { return connected_; }
  bool accepted() const { return accepted_.load(); }
  std::optional<std::string> last(const std::string& leaf) {
    std::lock_guard lock{mutex_};
    const auto it = last_.find("nxtloop/" + site_ + "/" + leaf);
    return it == last_.end() ? std::nullopt : std::optional{it->second};
  }
  std::optional<json> state(const std::string& robot) {
    auto s = last(robot + "/state");
    return s ? std::optional{json::parse(*s)} : std::nullopt;
  }
  std::vector<std::uint64_t> a1_cycles() {
    std::lock_guard lock{mutex_};
    return a1_cycles_;
  }
  std::vector<std::pair<std::string, std::string>> replies() {
    std::lock_guard lock{mutex_};
    return replies_;
  }
  void command(const std::string& robot, const std::string& verb, const std::string& body) {
    const auto t = "nxtloop/" + site_ + "/" + robot + "/cmd/" + verb;
    mosquitto_publish(m_, nullptr, t.c_str(), static_cast<int>(body.size()), body.data(), 1, false);
  }

 private:
  std::string site_;
  mosquitto* m_ = nullptr;
  bool connected_ = false;
  std::atomic<bool> accepted_{false};
  std::mutex mutex_;
  std::map<std::string, std::string> last_;
  std::vector<std::pair<std::string, std::string>> replies_;
  std::vector<std::uint64_t> a1_cycles_;
};

struct Broker {
  // ws_port: a websockets listener too (for the dashboard), bound to the loopback interface.
  Broker(const std::filesystem::path& dir, int port, int ws_port = 0, std::string extra = "")
      : dir_(dir), port_(port), ws_port_(ws_port), extra_(std::move(extra)) {
    start();
  }
  void start() {
    std::ofstream conf{dir_ / "mosquitto.conf"};
    conf << "listener " << port_ << " 127.0.0.1\nlog_dest none\n"
         << (extra_.empty() ? "allow_anonymous true\n" : extra_);
    if (ws_port_ > 0) conf << "listener " << ws_port_ << "\nbind_interface lo\nsocket_domain ipv4\nprotocol websockets\n";
    conf.close();
    process = std::make_unique<ChildProcess>(std::vector<std::string>{kBroker, "-c", (dir_ / "mosquitto.conf").string()});
    // Ready when a client connects.
    eventually([&] { return Listener{port_, "probe"}.connected(); }, 10s);
  }
  void stop() { process.reset(); }
  std::filesystem::path dir_;
  int port_;
  int ws_port_;
  std::string extra_;
  std::unique_ptr<ChildProcess> process;
};

struct Daemon {
  Daemon(const std::filesystem::path& dir, const std::string& name, int broker_port, const std::string& site,
         const std::string& robots, int ws_port = 0, const std::string& mqtt_extra = "") {
    const auto config = dir / (name + ".toml");
    std::ofstream{config} << "[server]\nlisten = \"127.0.0.1:0\"\nlog_dir = \"" << (dir / name).string() << "\"\n"
                          << "[mqtt]\nurl = \"mqtt://127.0.0.1:" << broker_port << "\"\nsite = \"" << site
                          << "\"\nclient_id = \"" << name << "\"\n"
                          << (ws_port > 0 ? "websocket_url = \"ws://127.0.0.1:" + std::to_string(ws_port) + "\"\n" : "")
                          << mqtt_extra << robots;
    process = std::make_unique<ChildProcess>(
        std::vector<std::string>{NXTLOOPD_BIN, "--config", config.string(), "--log-level", "error"});
    auto ready = process->read_line(20s);
    if (ready && ready->rfind("ready http://127.0.0.1:", 0) == 0) {
      const auto url = ready->substr(6, ready->find(' ', 6) - 6);
      port = std::stoi(url.substr(url.rfind(':') + 1));
    }
  }
  json get(const std::string& path) {
    httplib::Client c{"127.0.0.1", port};
    auto res = c.Get(path);
    return res && res->status == 200 ? json::parse(res->body) : json{};
  }
  std::unique_ptr<ChildProcess> process;
  int port = -1;
};

std::string robots(const std::string& p) {
  return "[[robot]]\nname = \"" + p + "1\"\nexperiment = \"orientation\"\ntarget_deg = 90\nrate_hz = 20\n" +
         "[[robot]]\nname = \"" + p + "2\"\nexperiment = \"idle\"\n";
}

TEST(Mqtt, TwoDaemonsOneBrokerCommandsRestartsAndTheLastWill) {
  if (::access(kBroker, X_OK) != 0) GTEST_SKIP() << "mosquitto is not installed (scripts/setup installs it)";
  const auto dir = std::filesystem::temp_directory_path() / ("nxtloop-mqtt-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const int port = free_port();
  const std::string site = "t" + std::to_string(::getpid());
  Broker broker{dir, port};
  Daemon d1{dir, "d1", port, site, robots("a")};
  Daemon d2{dir, "d2", port, site, robots("b")};
  ASSERT_GT(d1.port, 0);
  ASSERT_GT(d2.port, 0);
  Listener bus{port, site};
  ASSERT_TRUE(bus.connected());
  // Every robot's state (the API's object, retained), both daemons online, telemetry flowing.
  ASSERT_TRUE(eventually(
      [&] {
        return bus.state("a1") && bus.state("a2") && bus.state("b1") && bus.state("b2") &&
               bus.last("daemon/d1") == "online" && bus.last("daemon/d2") == "online" && bus.last("a1/telemetry");
      },
      20s));
  EXPECT_EQ((*bus.state("b1"))["name"], "b1");
  EXPECT_EQ((*bus.state("a1"))["state"], "running");
  const auto sample = json::parse(*bus.last("a1/telemetry"));
  for (const char* key : {"cycle", "t_s", "heading_deg", "error_deg", "power_a", "power_b", "state"}) {
    EXPECT_TRUE(sample.contains(key)) << key;
  }

  // Every sample of a1 (20 Hz), in order.
  ASSERT_TRUE(eventually([&] { return bus.a1_cycles().size() >= 30; }, 10s));
  const auto cycles = bus.a1_cycles();
  for (std::size_t i = 1; i < cycles.size(); ++i) EXPECT_EQ(cycles[i], cycles[i - 1] + 1) << i;

  // A command through the broker reaches its robot, and only it.
  bus.command("b2", "setpoint", R"({"target_deg": 45, "id": "x1"})");
  ASSERT_TRUE(eventually([&] { return bus.replies().size() >= 1; }, 10s));
  EXPECT_EQ(bus.replies()[0].first, "nxtloop/" + site + "/b2/reply");
  EXPECT_EQ(json::parse(bus.replies()[0].second), json::parse(R"({"ok": true, "verb": "setpoint", "id": "x1"})"));
  ASSERT_TRUE(eventually([&] { return (*bus.state("b2"))["target_deg"] == 45.0; }, 10s));
  EXPECT_EQ(d2.get("/api/robots/b2")["target_deg"], 45.0);
  EXPECT_EQ(d1.get("/api/robots/a2")["target_deg"], 90.0);
  EXPECT_EQ(d2.get("/api/robots/b1")["target_deg"], 90.0);
  // A bad one gets its error on the reply topic, and changes nothing.
  bus.command("a2", "gains", R"({"ge": 1})");
  ASSERT_TRUE(eventually([&] { return bus.replies().size() >= 2; }, 10s));
  EXPECT_EQ(bus.replies()[1].first, "nxtloop/" + site + "/a2/reply");
  EXPECT_EQ(json::parse(bus.replies()[1].second),
            json::parse(R"({"ok": false, "verb": "gains", "error": "missing \"gr\""})"));

  // The broker goes away: the robots run on; it comes back: the states come back.
  const auto cycles_before = d1.get("/api/robots/a1")["counters"]["cycles"].get<std::uint64_t>();
  broker.stop();
  std::this_thread::sleep_for(1500ms);
  const auto during = d1.get("/api/robots/a1");
  EXPECT_GT(during["counters"]["cycles"].get<std::uint64_t>(), cycles_before + 20) << "the robot waited on the broker";
  EXPECT_EQ(during["state"], "running");
  broker.start();
  Listener again{port, site};
  ASSERT_TRUE(again.connected());
  EXPECT_TRUE(eventually(
      [&] {
        return again.state("a1") && again.state("a2") && again.state("b1") && again.state("b2") &&
               again.last("daemon/d1") == "online" && again.last("daemon/d2") == "online";
      },
      30s))
      << "the daemons did not come back to the restarted broker";
  EXPECT_EQ((*again.state("b2"))["target_deg"], 45.0);

  // A daemon killed outright: its last will.
  ::kill(d2.process->pid(), SIGKILL);
  EXPECT_TRUE(eventually([&] { return again.last("daemon/d2") == "offline"; }, 10s));
  EXPECT_EQ(again.last("daemon/d1"), "online");
  d1.process->terminate();
  std::filesystem::remove_all(dir);
}

// Issue 24, item 2: a setpoint whose "id" was an array nested 200 000 deep (400 KB) crashed
// the daemon (the reply echoed it, recursively); payloads had no size limit. Now a payload
// over 16 KiB is refused unread, one nested past 32 levels is refused before it is parsed, an
// id is echoed only when a short scalar, and a controller over the file's limits is refused
// (then start runs the robot on its previous controller: the fiber's stack holds).
TEST(Mqtt, AHostileCommandIsRefusedAndTheDaemonLivesOn) {
  if (::access(kBroker, X_OK) != 0) GTEST_SKIP() << "mosquitto is not installed (scripts/setup installs it)";
  const auto dir = std::filesystem::temp_directory_path() / ("nxtloop-mqtt-hostile-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const int port = free_port();
  const std::string site = "h" + std::to_string(::getpid());
  Broker broker{dir, port};
  Daemon d{dir, "d", port, site, robots("s")};
  ASSERT_GT(d.port, 0);
  Listener bus{port, site};
  ASSERT_TRUE(bus.connected());
  ASSERT_TRUE(eventually([&] { return bus.state("s1") && bus.state("s2"); }, 20s));
  const std::string deep = std::string(200000, '[') + std::string(200000, ']');
  bus.command("s2", "setpoint", "{\"target_deg\": 10, \"id\": " + deep + "}");
  bus.command("s2", "setpoint", "{\"target_deg\": 10, \"id\": " + std::string(5000, '[') + std::string(5000, ']') + "}");
  bus.command("s2", "setpoint", "{\"target_deg\": 11, \"id\": [[[1]]]}");
  bus.command("s2", "setpoint", "{\"target_deg\": 12, \"id\": \"" + std::string(100, 'x') + "\"}");
  std::string formula = "x";
  for (int i = 0; i < 1499; ++i) formula += "+x";
  const std::string fll =
      "Engine: deep\nInputVariable: error\n  range: -180 180\n  term: deep Function " + formula +
      "\n  term: p Ramp -180 180\nInputVariable: rate\n  range: -1 1\n  term: any Rectangle -1 1\nOutputVariable: u\n"
      "  range: -100 100\n  defuzzifier: WeightedAverage\n  default: 0\n  term: p Constant 50\nRuleBlock: r\n"
      "  conjunction: Minimum\n  activation: General\n  rule: if error is deep then u is p\n";
  bus.command("s2", "controller", json{{"kind", "fll"}, {"name", "deep.fll"}, {"text", fll}}.dump());
  bus.command("s2", "start", "");
  ASSERT_TRUE(eventually([&] { return bus.replies().size() >= 6; }, 20s)) << bus.replies().size();
  const auto replies = bus.replies();
  const auto reply = [&](std::size_t i) { return json::parse(replies.at(i).second); };
  EXPECT_EQ(reply(0)["ok"], false);
  EXPECT_NE(reply(0)["error"].get<std::string>().find("at most 16 KiB"), std::string::npos) << reply(0);
  EXPECT_EQ(reply(1)["ok"], false);
  EXPECT_NE(reply(1)["error"].get<std::string>().find("nested over 32"), std::string::npos) << reply(1);
  EXPECT_EQ(reply(2)["ok"], true);
  EXPECT_FALSE(reply(2).contains("id")) << reply(2);  // not a scalar: not echoed
  EXPECT_EQ(reply(3)["ok"], true);
  EXPECT_FALSE(reply(3).contains("id")) << reply(3);  // over 64 bytes: not echoed
  EXPECT_EQ(reply(4)["ok"], false);
  EXPECT_NE(reply(4)["error"].get<std::string>().find("deep.fll:"), std::string::npos) << reply(4);
  EXPECT_EQ(reply(5)["ok"], true);
  ASSERT_TRUE(eventually([&] { return d.get("/api/robots/s2")["state"] == "running"; }, 10s));
  EXPECT_EQ(d.get("/api/robots/s2")["target_deg"], 12.0);
  EXPECT_TRUE(d.get("/api/robots").is_array()) << "the daemon stopped answering";
  d.process->terminate();
  std::filesystem::remove_all(dir);
}

// The example broker ACL (daemon/examples/mosquitto/nxtloop.acl): a daemon's account for its
// robots, a student's account named as their robot commands it and only it.
TEST(Mqtt, TheExampleAclLetsAStudentCommandOnlyTheirRobot) {
  if (::access(kBroker, X_OK) != 0 || ::access("/usr/bin/mosquitto_passwd", X_OK) != 0) {
    GTEST_SKIP() << "mosquitto is not installed (scripts/setup installs it)";
  }
  const auto dir = std::filesystem::temp_directory_path() / ("nxtloop-mqtt-acl-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto passwd = dir / "passwd";
  std::ofstream{passwd} << "";
  for (const auto& [user, password] : {std::pair{"daemon-pc2", "d2pw"}, std::pair{"r3", "r3pw"}}) {
    const std::string cmd = "/usr/bin/mosquitto_passwd -b " + passwd.string() + " " + user + " " + password;
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  }
  // A copy of the example beside the passwords: mosquitto started as root reads its files as
  // the user mosquitto, which may not enter the checkout's folders (a mktemp -d clone).
  const auto acl = dir / "nxtloop.acl";
  std::filesystem::copy_file(NXTLOOP_EXAMPLES_DIR "/mosquitto/nxtloop.acl", acl,
                             std::filesystem::copy_options::overwrite_existing);
  std::filesystem::permissions(dir, std::filesystem::perms::owner_all | std::filesystem::perms::group_read |
                                        std::filesystem::perms::group_exec | std::filesystem::perms::others_read |
                                        std::filesystem::perms::others_exec);
  const int port = free_port();
  Broker broker{dir, port, 0, "allow_anonymous false\npassword_file " + passwd.string() + "\nacl_file " + acl.string() + "\n"};
  Daemon d{dir, "pc2", port, "classroom",
           "[[robot]]\nname = \"r3\"\nexperiment = \"idle\"\n[[robot]]\nname = \"r4\"\nexperiment = \"idle\"\n", 0,
           "username = \"daemon-pc2\"\npassword = \"d2pw\"\n"};
  ASSERT_GT(d.port, 0);
  Listener student{port, "classroom", "r3", "r3pw"};
  ASSERT_TRUE(eventually([&] { return student.accepted() && student.state("r3") && student.state("r4"); }, 20s))
      << "the student reads the class's states";
  student.command("r3", "setpoint", R"({"target_deg": 30, "id": 1})");
  student.command("r4", "setpoint", R"({"target_deg": 40, "id": 2})");  // not theirs: the broker drops it
  ASSERT_TRUE(eventually([&] { return d.get("/api/robots/r3")["target_deg"] == 30.0; }, 10s));
  ASSERT_TRUE(eventually([&] { return !student.replies().empty(); }, 10s));
  std::this_thread::sleep_for(1s);
  EXPECT_EQ(d.get("/api/robots/r4")["target_deg"], 90.0) << "a student commanded another's robot";
  EXPECT_EQ(student.replies().size(), 1u);
  d.process->terminate();
  std::filesystem::remove_all(dir);
}

// One page, served by one daemon, shows every robot of both through the broker's websockets:
// every sample of the heading plot, a path robot's trajectory, the overview table; a command
// to the other daemon's robot goes through the broker to it.
TEST(Mqtt, OneDashboardShowsEveryRobotOfEveryDaemon) {
  if (::access(kBroker, X_OK) != 0) GTEST_SKIP() << "mosquitto is not installed (scripts/setup installs it)";
  if (!testing::HeadlessChromium::installed()) GTEST_SKIP() << "chromium is not installed (scripts/setup installs it)";
  const auto dir = std::filesystem::temp_directory_path() / ("nxtloop-mqtt-page-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const int port = free_port(), ws = free_port();
  const std::string site = "p" + std::to_string(::getpid());
  Broker broker{dir, port, ws};
  const std::string path_robot = "[[robot]]\nname = \"b2\"\nexperiment = \"path\"\nwaypoints = [[1, 1], [0, 2]]\n";
  Daemon d1{dir, "d1", port, site, robots("a"), ws};
  Daemon d2{dir, "d2", port, site,
            "[[robot]]\nname = \"b1\"\nexperiment = \"orientation\"\ntarget_deg = 90\nrate_hz = 20\n" + path_robot, ws};
  ASSERT_GT(d1.port, 0);
  ASSERT_GT(d2.port, 0);
  testing::HeadlessChromium browser{(dir / "profile").string()};
  ASSERT_TRUE(browser.started()) << browser.error();
  const auto tab = browser.open(fmt::format("http://127.0.0.1:{}/", d1.port), 30s);
  ASSERT_TRUE(tab.has_value()) << browser.error();
  const std::string panels =
      "[...document.querySelectorAll('section.robot')].map(s => ({name: s.dataset.name, daemon: s.dataset.daemon,"
      " points: Number(s.dataset.points || 0), gaps: Number(s.dataset.gaps || 0),"
      " path: Number(s.dataset.pathPoints || 0)})).sort((a, b) => a.name < b.name ? -1 : 1)";
  const auto shown = browser.wait_for(
      *tab, panels,
      [](const json& v) {
        if (!v.is_array() || v.size() != 4) return false;
        for (int i : {0, 2, 3}) {  // a2 is idle: no samples
          if (v[i]["points"].get<int>() < 30) return false;
        }
        return v[3]["path"].get<int>() >= 30;  // b2, the path robot
      },
      60s);
  ASSERT_TRUE(shown.is_array() && shown.size() == 4) << shown.dump() << " " << browser.error();
  EXPECT_EQ(shown[0]["name"], "a1");
  EXPECT_EQ(shown[0]["daemon"], "d1");
  EXPECT_EQ(shown[2]["name"], "b1");
  EXPECT_EQ(shown[2]["daemon"], "d2");
  EXPECT_GE(shown[3]["path"].get<int>(), 30) << shown.dump();
  for (int i : {0, 2, 3}) {
    EXPECT_GE(shown[i]["points"].get<int>(), 30) << shown[i].dump();
    EXPECT_EQ(shown[i]["gaps"], 0) << "a sample was not plotted: " << shown[i].dump();
  }
  EXPECT_EQ(shown[1]["points"], 0) << "a2 is idle";
  const auto rows = browser.evaluate(*tab, "document.getElementById('overview').dataset.rows", 10s);
  ASSERT_TRUE(rows.has_value());
  EXPECT_EQ(*rows, "4");
  // A command from d1's page to d2's robot, through the broker.
  const auto sent = browser.evaluate(
      *tab, "command('b1', 'setpoint', {target_deg: 30}).then(r => 'ok').catch(e => e.message)", 10s);
  ASSERT_TRUE(sent.has_value()) << browser.error();
  EXPECT_EQ(*sent, "ok") << "the reply did not come back to the page";
  EXPECT_TRUE(eventually([&] { return d2.get("/api/robots/b1")["target_deg"] == 30.0; }, 10s))
      << "the command did not reach b1's daemon";
  EXPECT_EQ(browser.close(), 0);
  d1.process->terminate();
  d2.process->terminate();
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace nxtloop::daemon
