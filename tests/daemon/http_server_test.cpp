// SPDX-License-Identifier: GPL-3.0-or-later
// The classroom service's HTTP server on loopback: request framing, keep-alive, streams
// that hold no worker (up to the limit, then 503), control requests ahead of queries, slow
// senders and slow readers cut off, TLS. Nothing here asserts a wall-clock time: waits are
// for events, bounded only so that a broken server fails the test instead of hanging it.
#include "daemon/service/http_server.hpp"
#include "tests/support/raw_http_client.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <gtest/gtest.h>
#include <openssl/ssl.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <thread>

namespace nxtloop::daemon {
namespace {

using namespace std::chrono_literals;
using testing::RawClient;

TEST(RequestExtent, ContentLengthChunkedAndLimits) {
  auto x = request_extent("GET /a HTTP/1.1\r\nHost: h\r\n\r\n", 8192, 16384);
  EXPECT_TRUE(x.complete);
  EXPECT_EQ(x.length, 28u);
  EXPECT_EQ(x.head.method, "GET");
  EXPECT_EQ(x.head.header("host"), "h");

  x = request_extent("POST /b%2Fc?q=1 HTTP/1.1\r\nContent-Length: 5\r\n\r\nab", 8192, 16384);
  EXPECT_FALSE(x.complete);
  EXPECT_EQ(x.head.path, "/b/c");
  x = request_extent("POST /b HTTP/1.1\r\ncontent-length: 5\r\n\r\nabcdeGET", 8192, 16384);
  EXPECT_TRUE(x.complete);
  EXPECT_EQ(x.length, 44u);  // the next request's bytes are not this one's

  const std::string chunked = "POST /c HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n3\r\nabc\r\n0\r\n\r\n";
  x = request_extent(chunked, 8192, 16384);
  EXPECT_TRUE(x.complete);
  EXPECT_EQ(x.length, chunked.size());
  EXPECT_FALSE(request_extent(chunked.substr(0, chunked.size() - 2), 8192, 16384).complete);

  EXPECT_EQ(request_extent("POST / HTTP/1.1\r\nContent-Length: 20000\r\n\r\n", 8192, 16384).error_status, 413);
  EXPECT_EQ(request_extent("GET / HTTP/1.1\r\nX: " + std::string(9000, 'a'), 8192, 16384).error_status, 431);
  EXPECT_EQ(request_extent("POST / HTTP/1.1\r\nContent-Length: 1\r\nTransfer-Encoding: chunked\r\n\r\n", 8192, 16384)
                .error_status,
            400);
  EXPECT_EQ(request_extent("POST / HTTP/1.1\r\nContent-Length: 1\r\nContent-Length: 2\r\n\r\n", 8192, 16384).error_status,
            400);
  EXPECT_EQ(request_extent("POST / HTTP/1.1\r\nContent-Length: -1\r\n\r\n", 8192, 16384).error_status, 400);
  EXPECT_EQ(request_extent("NONSENSE\r\n\r\n", 8192, 16384).error_status, 400);
  EXPECT_EQ(request_extent("BREW /pot HTTP/1.1\r\n\r\n", 8192, 16384).error_status, 405);
  EXPECT_EQ(request_extent("get / HTTP/1.1\r\n\r\n", 8192, 16384).error_status, 405);
  EXPECT_EQ(request_extent("GET / HTTP/2.0\r\n\r\n", 8192, 16384).error_status, 400);
  EXPECT_EQ(request_extent("GET ?x HTTP/1.1\r\n\r\n", 8192, 16384).error_status, 400);
  EXPECT_EQ(request_extent("GET / HTTP/1.1\nHost: x\n\n", 8192, 16384).error_status, 400);
  EXPECT_EQ(request_extent("POST / HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\nzz\r\n", 8192, 16384).error_status, 400);
}

// An event stream of `chunk` bytes per poll (a firehose, to fill a slow reader's buffers),
// counting how many exist.
std::atomic<int> live_streams{0};
class TestStream final : public EventStream {
 public:
  explicit TestStream(std::size_t chunk) : chunk_(chunk) { ++live_streams; }
  ~TestStream() override { --live_streams; }
  bool poll(std::string& out) override {
    out += "data: " + std::string(chunk_, 'x') + "\n\n";
    return true;
  }

 private:
  std::size_t chunk_;
};

struct Served {
  explicit Served(HttpServerOptions o, std::size_t chunk = 10) {
    router.Get("/hello", [](const httplib::Request&, httplib::Response& res) { res.set_content("hi", "text/plain"); });
    router.Post("/echo", [](const httplib::Request& req, httplib::Response& res) { res.set_content(req.body, "text/plain"); });
    server = std::make_unique<HttpServer>(router, std::move(o), [chunk](const RequestHead& h) {
      StreamOpening s;
      if (h.path == "/stream") {
        s.status = 200;
        s.stream = std::make_unique<TestStream>(chunk);
      } else if (h.path == "/forbidden-stream") {
        s.status = 401;
        s.error_body = "{\"error\": \"no\"}\n";
      }
      return s;
    });
    auto bound = server->bind("127.0.0.1", 0);
    EXPECT_TRUE(bound) << bound.error();
    port = bound ? *bound : -1;
    thread = std::thread{[this] { server->serve(); }};
  }
  ~Served() {
    server->stop();
    thread.join();
  }
  template <class Pred>
  static bool eventually(Pred p, std::chrono::milliseconds bound = 20s) {
    const auto end = std::chrono::steady_clock::now() + bound;
    while (std::chrono::steady_clock::now() < end) {
      if (p()) return true;
      std::this_thread::sleep_for(10ms);
    }
    return p();
  }
  HttpRouter router;
  std::unique_ptr<HttpServer> server;
  int port = -1;
  std::thread thread;
};

TEST(HttpServer, WithNoConnectionTheLoopSleepsUntilOneComes) {
  Served s{HttpServerOptions{}};
  // Let the loop reach its wait (a wake-up or two on the way), then count: 300 ms idle is
  // 6 stream ticks at the default 50 ms, and none may come.
  std::this_thread::sleep_for(100ms);
  const auto before = s.server->counters().loop_wakeups.load();
  std::this_thread::sleep_for(300ms);
  EXPECT_EQ(s.server->counters().loop_wakeups.load(), before);
  // A connection wakes it and is served.
  httplib::Client client{"127.0.0.1", s.port};
  auto res = client.Get("/hello");
  ASSERT_TRUE(res);
  EXPECT_EQ(res->body, "hi");
  EXPECT_GT(s.server->counters().loop_wakeups.load(), before);
}

TEST(HttpServer, KeepAlivePipeliningAndChunkedBodies) {
  Served s{HttpServerOptions{}};
  RawClient c{s.port};
  ASSERT_TRUE(c.connected);
  // Two requests in one write, the second with a chunked body: two answers, in order.
  c.send("GET /hello HTTP/1.1\r\nHost: x\r\n\r\n"
         "POST /echo HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n5\r\nhello\r\n0\r\n\r\n");
  const auto got = c.read_until("hello");
  EXPECT_EQ(got.find("HTTP/1.1 200 OK"), 0u) << got;
  EXPECT_NE(got.find("\r\n\r\nhi"), std::string::npos) << got;
  EXPECT_GT(got.find("hello"), got.find("\r\n\r\nhi")) << got;
  // The connection is still open for a third.
  c.got.clear();
  c.send("GET /hello HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
  EXPECT_TRUE(c.wait_closed());
  EXPECT_NE(c.got.find("\r\n\r\nhi"), std::string::npos) << c.got;

  httplib::Client client{"127.0.0.1", s.port};
  for (int i = 0; i < 20; ++i) {
    auto res = client.Get("/hello");
    ASSERT_TRUE(res);
    EXPECT_EQ(res->body, "hi");
  }
  auto missing = client.Get("/nowhere");
  ASSERT_TRUE(missing);
  EXPECT_EQ(missing->status, 404);
}

TEST(HttpServer, StreamsHoldNoWorkerUpToTheLimitThen503) {
  HttpServerOptions o;
  o.workers = 1;  // one worker: a stream that held it would block every request
  o.max_streams = 40;
  o.max_connections_per_client = 64;  // every client here is 127.0.0.1
  Served s{o};
  std::vector<std::unique_ptr<RawClient>> streams;
  for (std::size_t i = 0; i < o.max_streams; ++i) {
    streams.push_back(std::make_unique<RawClient>(s.port));
    streams.back()->send("GET /stream HTTP/1.1\r\nHost: x\r\n\r\n");
  }
  for (auto& c : streams) {
    const auto got = c->read_until("data: ");
    ASSERT_EQ(got.find("HTTP/1.1 200 OK\r\nContent-Type: text/event-stream"), 0u) << got;
  }
  EXPECT_EQ(s.server->counters().streams.load(), o.max_streams);
  // Every request is still answered, by the one worker.
  httplib::Client client{"127.0.0.1", s.port};
  client.set_read_timeout(20, 0);
  for (int i = 0; i < 10; ++i) {
    auto res = client.Get("/hello");
    ASSERT_TRUE(res);
    EXPECT_EQ(res->status, 200);
  }
  // One more stream: 503 with Retry-After and a JSON error, then closed.
  RawClient extra{s.port};
  extra.send("GET /stream HTTP/1.1\r\nHost: x\r\n\r\n");
  ASSERT_TRUE(extra.wait_closed());
  EXPECT_EQ(extra.got.find("HTTP/1.1 503"), 0u) << extra.got;
  EXPECT_NE(extra.got.find("Retry-After: 5"), std::string::npos);
  EXPECT_NE(extra.got.find("\"error\""), std::string::npos);
  EXPECT_EQ(s.server->counters().refused_streams.load(), 1u);
  // An error before the stream opens is answered by the loop.
  RawClient refused{s.port};
  refused.send("GET /forbidden-stream HTTP/1.1\r\n\r\n");
  ASSERT_TRUE(refused.wait_closed());
  EXPECT_EQ(refused.got.find("HTTP/1.1 401"), 0u) << refused.got;
  // Hanging up ends a stream: its slot is free again.
  streams.pop_back();
  ASSERT_TRUE(Served::eventually([&] { return s.server->counters().streams.load() == o.max_streams - 1; }));
  RawClient again{s.port};
  again.send("GET /stream HTTP/1.1\r\nHost: x\r\n\r\n");
  EXPECT_NE(again.read_until("data: ").find("200 OK"), std::string::npos);
}

TEST(HttpServer, ControlRequestsAreServedBeforeQueuedQueries) {
  HttpServerOptions o;
  o.workers = 1;
  Served s{o};
  std::mutex m;
  std::condition_variable cv;
  bool release = false;
  std::vector<std::string> order;
  s.router.Get("/slow", [&](const httplib::Request&, httplib::Response& res) {
    std::unique_lock lock{m};
    cv.wait(lock, [&] { return release; });
    order.push_back("slow");
    res.set_content("slow", "text/plain");
  });
  s.router.Get("/query", [&](const httplib::Request&, httplib::Response& res) {
    std::lock_guard lock{m};
    order.push_back("query");
    res.set_content("q", "text/plain");
  });
  s.router.Post("/stop", [&](const httplib::Request&, httplib::Response& res) {
    std::lock_guard lock{m};
    order.push_back("stop");
    res.set_content("stopped", "text/plain");
  });
  RawClient slow{s.port};
  slow.send("GET /slow HTTP/1.1\r\n\r\n");
  ASSERT_TRUE(Served::eventually([&] { return s.server->counters().query_requests.load() == 1; }));
  std::vector<std::unique_ptr<RawClient>> queries;
  for (int i = 0; i < 5; ++i) {
    queries.push_back(std::make_unique<RawClient>(s.port));
    queries.back()->send("GET /query HTTP/1.1\r\n\r\n");
  }
  ASSERT_TRUE(Served::eventually([&] { return s.server->counters().query_requests.load() == 6; }));
  RawClient stop{s.port};
  stop.send("POST /stop HTTP/1.1\r\nContent-Length: 0\r\n\r\n");
  ASSERT_TRUE(Served::eventually([&] { return s.server->counters().control_requests.load() == 1; }));
  {
    std::lock_guard lock{m};
    release = true;
  }
  cv.notify_all();
  EXPECT_NE(stop.read_until("stopped").find("stopped"), std::string::npos);
  for (auto& q : queries) q->read_until("\r\n\r\nq");
  std::lock_guard lock{m};
  ASSERT_EQ(order.size(), 7u);
  EXPECT_EQ(order[0], "slow");
  EXPECT_EQ(order[1], "stop");  // ahead of the five queries that came before it
}

TEST(HttpServer, SlowSendersGet408AndSlowReadersAreCutOff) {
  HttpServerOptions o;
  o.request_timeout_s = 0.3;
  o.write_timeout_s = 0.5;
  o.stream_backlog_bytes = 1 << 20;
  Served s{o, /*chunk=*/64 * 1024};
  RawClient slow{s.port};
  slow.send("GET /hello HTTP/1.1\r\nHost: x\r\n");  // and never the empty line
  ASSERT_TRUE(slow.wait_closed());
  EXPECT_EQ(slow.got.find("HTTP/1.1 408"), 0u) << slow.got;
  EXPECT_EQ(s.server->counters().timed_out.load(), 1u);

  // A stream whose client reads nothing: the kernel's buffers fill, then the server's
  // backlog, then it is cut off; the stream is gone and the server serves on.
  RawClient stuck{s.port};
  const int small = 4096;
  ::setsockopt(stuck.fd, SOL_SOCKET, SO_RCVBUF, &small, sizeof small);
  stuck.send("GET /stream HTTP/1.1\r\n\r\n");
  ASSERT_TRUE(Served::eventually([&] { return s.server->counters().slow_readers_cut.load() == 1; }, 60s));
  ASSERT_TRUE(Served::eventually([&] { return live_streams.load() == 0; }));
  httplib::Client client{"127.0.0.1", s.port};
  auto res = client.Get("/hello");
  ASSERT_TRUE(res);
  EXPECT_EQ(res->body, "hi");
}

TEST(HttpServer, TooManyConnectionsGet503) {
  // With no token hook every connection is trusted: none is closed to make room.
  HttpServerOptions o;
  o.max_connections = 4;
  Served s{o};
  std::vector<std::unique_ptr<RawClient>> held;
  for (int i = 0; i < 4; ++i) held.push_back(std::make_unique<RawClient>(s.port));
  ASSERT_TRUE(Served::eventually([&] { return s.server->counters().connections.load() == 4; }));
  RawClient fifth{s.port};
  ASSERT_TRUE(fifth.wait_closed());
  EXPECT_EQ(fifth.got.find("HTTP/1.1 503"), 0u) << fifth.got;
  held.clear();
  ASSERT_TRUE(Served::eventually([&] { return s.server->counters().connections.load() == 0; }));
}

TEST(HttpServer, ServesHttpsWithTheConfiguredCertificate) {
  const auto dir = std::filesystem::temp_directory_path() / ("nxtloop-tls-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto cert = (dir / "cert.pem").string(), key = (dir / "key.pem").string();
  // The README's command for a self-signed certificate.
  const auto cmd = "openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -days 1 -subj /CN=localhost "
                   "-addext subjectAltName=IP:127.0.0.1 -keyout " + key + " -out " + cert + " 2>/dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  HttpServerOptions o;
  o.tls_cert_file = cert;
  o.tls_key_file = key;
  {
    Served s{o};
    ASSERT_TRUE(s.server->tls());
    httplib::SSLClient client{"127.0.0.1", s.port};
    client.set_ca_cert_path(cert.c_str());
    client.enable_server_certificate_verification(true);
    for (int i = 0; i < 3; ++i) {
      auto res = client.Post("/echo", std::string(5000, 'e'), "text/plain");
      ASSERT_TRUE(res) << httplib::to_string(res.error());
      EXPECT_EQ(res->body, std::string(5000, 'e'));
    }
    // A plain-HTTP client gets nothing useful and the server goes on.
    RawClient plain{s.port};
    plain.send("GET /hello HTTP/1.1\r\n\r\n");
    EXPECT_TRUE(plain.wait_closed());
    auto res = client.Get("/hello");
    ASSERT_TRUE(res);
    EXPECT_EQ(res->body, "hi");
    // A stream over TLS.
    std::string events;
    client.Get("/stream", [&](const char* d, std::size_t n) {
      events.append(d, n);
      return events.find("data: ") == std::string::npos;
    });
    EXPECT_NE(events.find("data: "), std::string::npos);
    // Issue 24, item 7: a client's renegotiation (TLS 1.2) is refused. OpenSSL 3.0 refuses it
    // by default already (SSL_OP_ALLOW_CLIENT_RENEGOTIATION is off), so this passed before
    // the server set SSL_OP_NO_RENEGOTIATION too; it keeps the refusal whatever the library's
    // defaults or its configuration file say.
    SSL_CTX* ctx = SSL_CTX_new(TLS_client_method());
    SSL_CTX_set_max_proto_version(ctx, TLS1_2_VERSION);
    RawClient raw{s.port};
    timeval bound{10, 0};
    ::setsockopt(raw.fd, SOL_SOCKET, SO_RCVTIMEO, &bound, sizeof bound);
    SSL* ssl = SSL_new(ctx);
    SSL_set_fd(ssl, raw.fd);
    ASSERT_EQ(SSL_connect(ssl), 1);
    const std::string get = "GET /hello HTTP/1.1\r\nHost: x\r\n\r\n";
    ASSERT_GT(SSL_write(ssl, get.data(), static_cast<int>(get.size())), 0);
    char buf[512];
    ASSERT_GT(SSL_read(ssl, buf, sizeof buf), 0);
    int renegotiated = SSL_renegotiate(ssl);
    if (renegotiated == 1) renegotiated = SSL_do_handshake(ssl);
    EXPECT_NE(renegotiated, 1) << "the server renegotiated";
    SSL_free(ssl);
    SSL_CTX_free(ctx);
  }
  // A key that is not the certificate's is refused at bind, with both names.
  HttpServerOptions bad = o;
  bad.tls_key_file = cert;
  HttpRouter router;
  HttpServer server{router, bad, HttpHooks{}};
  auto bound = server.bind("127.0.0.1", 0);
  ASSERT_FALSE(bound);
  EXPECT_NE(bound.error().find("TLS key"), std::string::npos) << bound.error();
  std::filesystem::remove_all(dir);
}

// Issue 24, item 7: a NUL (or any control character) in a header's name or value, or in the
// path once %XX is decoded, is a 400: "Content-Length\0: N" was skipped by the front end,
// so the body was read as a second, pipelined request; /static/index.html%00.png served
// index.html.
TEST(RequestExtent, ControlCharactersInHeadersAndThePathAre400) {
  using namespace std::string_literals;
  const auto status = [](const std::string& r) { return request_extent(r, 8192, 16384).error_status; };
  EXPECT_EQ(status("POST /a HTTP/1.1\r\nContent-Length\0: 5\r\n\r\nabcde"s), 400);
  EXPECT_EQ(status("GET /a HTTP/1.1\r\nX-A\x01: 1\r\n\r\n"s), 400);
  EXPECT_EQ(status("GET /a HTTP/1.1\r\nX(A): 1\r\n\r\n"s), 400);
  EXPECT_EQ(status("GET /a HTTP/1.1\r\nX-A: a\0b\r\n\r\n"s), 400);
  EXPECT_EQ(status("GET /a HTTP/1.1\r\nX-A: a\rb\r\n\r\n"s), 400);
  EXPECT_EQ(status("GET /a HTTP/1.1\r\nX-A: a\x7f\r\n\r\n"s), 400);
  EXPECT_EQ(status("GET /static/index.html%00.png HTTP/1.1\r\n\r\n"s), 400);
  EXPECT_EQ(status("GET /a%0d%0aX:%201 HTTP/1.1\r\n\r\n"s), 400);
  EXPECT_EQ(status("GET /a\x7f HTTP/1.1\r\n\r\n"s), 400);
  // What stays fine: a tab in a value, bytes over 0x7f, %20 in a path.
  EXPECT_EQ(status("GET /a%20b HTTP/1.1\r\nX-A: a\tb \xc3\xa9\r\n\r\n"s), 0);
  EXPECT_EQ(request_extent("GET /a%20b HTTP/1.1\r\n\r\n", 8192, 16384).head.path, "/a b");
}

// Issue 24, item 3: Range (and If-Range) never reach the router, so every answer is whole:
// cpp-httplib built 2 500 ranges of a 345 KB file into one 864 MB answer.
TEST(HttpServer, RangeHeadersAreIgnoredAndAnswersAreWhole) {
  Served s{HttpServerOptions{}};
  s.router.Get("/file", [](const httplib::Request&, httplib::Response& res) { res.set_content(std::string(1000, 'f'), "text/plain"); });
  std::string ranges = "bytes=0-";
  for (int i = 0; i < 200; ++i) ranges += ",0-";
  RawClient c{s.port};
  c.send("GET /file HTTP/1.1\r\nHost: x\r\nRange: " + ranges + "\r\nIF-RANGE: x\r\nConnection: close\r\n\r\n");
  ASSERT_TRUE(c.wait_closed());
  EXPECT_EQ(c.got.find("HTTP/1.1 200 OK"), 0u) << c.got.substr(0, 200);
  EXPECT_NE(c.got.find("Content-Length: 1000\r\n"), std::string::npos) << c.got.substr(0, 200);
  EXPECT_LT(c.got.size(), 1400u);
  RawClient one{s.port};
  one.send("GET /file HTTP/1.1\r\nHost: x\r\nrange: bytes=0-9\r\nConnection: close\r\n\r\n");
  ASSERT_TRUE(one.wait_closed());
  EXPECT_EQ(one.got.find("HTTP/1.1 200 OK"), 0u) << one.got.substr(0, 200);
}

// A server whose hooks say what the service says: a token "t", a control hook for POST
// /control (answered at once, or held until `release`), a slow lane for /slow.
struct Hooked {
  explicit Hooked(HttpServerOptions o) {
    router.Get("/hello", [](const httplib::Request&, httplib::Response& res) { res.set_content("hi", "text/plain"); });
    // A handler that holds its worker until release(), then answers `text`.
    const auto held = [this](std::string text) {
      return [this, text](const httplib::Request&, httplib::Response& res) {
        std::unique_lock lock{mutex};
        ++blocked;
        cv.notify_all();
        cv.wait(lock, [&] { return released; });
        res.set_content(text, "text/plain");
      };
    };
    router.Get("/block", held("unblocked"));
    router.Get("/slow", held("slow"));
    HttpHooks h;
    h.authorised = [](const RequestHead& head) { return head.header("authorization") == "Bearer t"; };
    h.control = [this](const RequestHead& head, std::string_view body, Respond respond) {
      if (head.path != "/control") return false;
      if (head.header("authorization") != "Bearer t") {
        respond(401, "{\"error\":\"token\"}\n");
      } else {
        respond(200, "{\"ok\":true,\"body\":\"" + std::string{body} + "\"}\n");
      }
      return true;
    };
    h.slow = [](const RequestHead& head) { return head.path == "/slow"; };
    server = std::make_unique<HttpServer>(router, std::move(o), std::move(h));
    auto bound = server->bind("127.0.0.1", 0);
    EXPECT_TRUE(bound) << bound.error();
    port = bound ? *bound : -1;
    thread = std::thread{[this] { server->serve(); }};
  }
  ~Hooked() {
    release();
    server->stop();
    thread.join();
  }
  void release() {
    std::lock_guard lock{mutex};
    released = true;
    cv.notify_all();
  }
  bool wait_blocked(int n) {
    std::unique_lock lock{mutex};
    return cv.wait_for(lock, 20s, [&] { return blocked >= n; });
  }
  HttpRouter router;
  std::unique_ptr<HttpServer> server;
  int port = -1;
  std::thread thread;
  std::mutex mutex;
  std::condition_variable cv;
  int blocked = 0;
  bool released = false;
};

const std::string kControl = "POST /control HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer t\r\nContent-Length: 4\r\n\r\nstop";

// Issue 24, items 5 and 4: a stop is answered by the loop itself, whatever the workers do
// (here the only worker is held by a request that never ends), and keeps its connection.
TEST(HttpServer, ControlRequestsAreAnsweredWithNoWorker) {
  HttpServerOptions o;
  o.workers = 1;
  Hooked s{o};
  RawClient holder{s.port, "127.0.0.3"};
  holder.send("GET /block HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer t\r\n\r\n");
  ASSERT_TRUE(s.wait_blocked(1));
  RawClient teacher{s.port, "127.0.0.2"};
  for (int i = 0; i < 3; ++i) {  // kept alive: three on one connection
    teacher.got.clear();
    teacher.send(kControl);
    const auto got = teacher.read_until("\"body\":\"stop\"}");
    EXPECT_EQ(got.find("HTTP/1.1 200 OK"), 0u) << got;
  }
  RawClient stranger{s.port, "127.0.0.4"};
  stranger.send("POST /control HTTP/1.1\r\nHost: x\r\nContent-Length: 0\r\n\r\n");
  EXPECT_EQ(stranger.read_until("token").find("HTTP/1.1 401"), 0u) << stranger.got;
  EXPECT_GE(s.server->counters().loop_answered.load(), 4u);
  s.release();
  EXPECT_NE(holder.read_until("unblocked").find("unblocked"), std::string::npos);
}

// Issue 24, item 4: 1 100 idle connections took every place (38 of 38 stops got 503). Now,
// past the limit, the oldest connection that has shown no token is closed for the new one,
// from the same address too; a connection that showed the token is kept.
TEST(HttpServer, TheOldestUntrustedConnectionMakesRoomForANewOne) {
  HttpServerOptions o;
  o.max_connections = 8;
  o.max_connections_per_client = 4;
  o.untrusted_timeout_s = 60;  // no deadline ends them here: only the limits
  Hooked s{o};
  RawClient trusted{s.port};
  trusted.send(kControl);
  ASSERT_EQ(trusted.read_until("\"body\"").find("HTTP/1.1 200"), 0u) << trusted.got;
  std::vector<std::unique_ptr<RawClient>> idle;  // the attacker, on the same address
  for (int i = 0; i < 4; ++i) idle.push_back(std::make_unique<RawClient>(s.port));
  ASSERT_TRUE(Served::eventually([&] { return s.server->counters().connections.load() == 5; }));
  // A fifth untrusted one from 127.0.0.1: the oldest idle one goes, not the trusted one
  // (which does not count against its address's limit).
  RawClient fifth{s.port};
  ASSERT_TRUE(idle.front()->wait_closed());
  fifth.send(kControl);
  EXPECT_EQ(fifth.read_until("\"body\"").find("HTTP/1.1 200"), 0u) << fifth.got;
  trusted.got.clear();
  trusted.send(kControl);
  EXPECT_EQ(trusted.read_until("\"body\"").find("HTTP/1.1 200"), 0u) << trusted.got;
  // Other addresses up to the server's limit, then one more: an untrusted one makes room.
  std::vector<std::unique_ptr<RawClient>> others;
  for (int i = 0; i < 3; ++i) others.push_back(std::make_unique<RawClient>(s.port, i < 2 ? "127.0.0.5" : "127.0.0.6"));
  ASSERT_TRUE(Served::eventually([&] { return s.server->counters().connections.load() == 8; }));
  RawClient teacher{s.port, "127.0.0.2"};
  teacher.send(kControl);
  EXPECT_EQ(teacher.read_until("\"body\"").find("HTTP/1.1 200"), 0u) << teacher.got;
  EXPECT_GE(s.server->counters().evicted.load(), 2u);
  EXPECT_EQ(s.server->counters().refused_connections.load(), 0u);
}

// A teacher's tabs, or a room behind one NAT address: connections that showed the token do
// not count against their address's limit.
TEST(HttpServer, TrustedConnectionsOfOneAddressAreNotLimitedByIt) {
  HttpServerOptions o;
  o.max_connections_per_client = 2;
  o.untrusted_timeout_s = 60;
  Hooked s{o};
  std::vector<std::unique_ptr<RawClient>> tabs;
  for (int i = 0; i < 6; ++i) {
    tabs.push_back(std::make_unique<RawClient>(s.port));
    tabs.back()->send(kControl);
    EXPECT_EQ(tabs.back()->read_until("\"body\"").find("HTTP/1.1 200"), 0u) << i << ": " << tabs.back()->got;
  }
  EXPECT_EQ(s.server->counters().evicted.load(), 0u);
  EXPECT_EQ(s.server->counters().connections.load(), 6u);
}

// A chunked control request is answered by the loop too (its body joined from its chunks);
// a body of more than 64 chunks, or with trailer fields (which the router would read as
// headers), is refused.
TEST(HttpServer, ChunkedControlRequestsAreAnsweredByTheLoopWithinBounds) {
  HttpServerOptions o;
  o.workers = 1;
  Hooked s{o};
  RawClient holder{s.port};
  holder.send("GET /block HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer t\r\n\r\n");
  ASSERT_TRUE(s.wait_blocked(1));  // the only worker is held
  RawClient chunked{s.port};
  chunked.send("POST /control HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer t\r\nTransfer-Encoding: chunked\r\n\r\n"
               "2\r\nst\r\n 2;ext=1\r\nop\r\n0\r\n\r\n");
  EXPECT_NE(chunked.read_until("\"body\":\"stop\"").find("\"body\":\"stop\""), std::string::npos) << chunked.got;
  std::string many;
  for (int i = 0; i < 65; ++i) many += "1\r\na\r\n";
  RawClient flood{s.port};
  flood.send("POST /control HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer t\r\nTransfer-Encoding: chunked\r\n\r\n" + many +
             "0\r\n\r\n");
  ASSERT_TRUE(flood.wait_closed());
  EXPECT_EQ(flood.got.find("HTTP/1.1 400"), 0u) << flood.got;
  RawClient trailers{s.port};
  trailers.send("POST /control HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer t\r\nTransfer-Encoding: chunked\r\n\r\n"
                "1\r\na\r\n0\r\nRange: bytes=0-,0-\r\n\r\n");
  ASSERT_TRUE(trailers.wait_closed());
  EXPECT_EQ(trailers.got.find("HTTP/1.1 400"), 0u) << trailers.got;
  s.release();
}

// A request for the slow lane without the token is refused by the loop: it takes none of
// the lane's places (its queue stays free for a teacher's upload). A body that begins like a
// Range header is left as it is.
TEST(HttpServer, TheSlowLaneTakesOnlyRequestsWithTheToken) {
  HttpServerOptions o;
  o.max_slow_queue = 1;
  Hooked s{o};
  s.router.Post("/echo", [](const httplib::Request& req, httplib::Response& res) { res.set_content(req.body, "text/plain"); });
  std::vector<std::unique_ptr<RawClient>> strangers;
  for (int i = 0; i < 4; ++i) {
    strangers.push_back(std::make_unique<RawClient>(s.port));
    strangers.back()->send("GET /slow HTTP/1.1\r\nHost: x\r\n\r\n");
    ASSERT_TRUE(strangers.back()->wait_closed());
    EXPECT_EQ(strangers.back()->got.find("HTTP/1.1 401"), 0u) << strangers.back()->got;
  }
  EXPECT_EQ(s.server->counters().refused_slow.load(), 0u);
  RawClient teacher{s.port};
  teacher.send("GET /slow HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer t\r\n\r\n");
  ASSERT_TRUE(s.wait_blocked(1));
  s.release();
  EXPECT_NE(teacher.read_until("slow").find("HTTP/1.1 200"), std::string::npos) << teacher.got;
  RawClient echo{s.port};
  echo.send("POST /echo HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer t\r\nContent-Length: 17\r\n\r\nrange: bytes=0-1\n");
  EXPECT_NE(echo.read_until("bytes=0-1").find("\r\n\r\nrange: bytes=0-1\n"), std::string::npos) << echo.got;
}

// A control hook's answer may come after the server is gone (a robot's run that ends after
// the service): it does nothing then.
TEST(HttpServer, AnAnswerAfterTheServerIsGoneDoesNothing) {
  std::mutex mutex;
  Respond kept;
  std::atomic<bool> taken{false};
  {
    HttpRouter router;
    HttpHooks h;
    h.control = [&](const RequestHead&, std::string_view, Respond respond) {
      std::lock_guard lock{mutex};
      kept = std::move(respond);
      taken = true;
      return true;
    };
    HttpServer server{router, HttpServerOptions{}, std::move(h)};
    auto bound = server.bind("127.0.0.1", 0);
    ASSERT_TRUE(bound);
    std::thread loop{[&] { server.serve(); }};
    RawClient c{*bound};
    c.send("POST /x HTTP/1.1\r\nHost: x\r\nContent-Length: 0\r\n\r\n");
    ASSERT_TRUE(Served::eventually([&] { return taken.load(); }));
    server.stop();
    loop.join();
  }
  kept(200, "{}\n");  // with the server destroyed
}

// Issue 24, item 4's slow variant (a byte every 4 s held 1 024 connections): before a valid
// token, a connection has untrusted_timeout_s to send a request whole and to stay idle.
TEST(HttpServer, UntrustedConnectionsHaveAShorterDeadline) {
  HttpServerOptions o;
  o.untrusted_timeout_s = 0.3;
  o.idle_timeout_s = 60;
  o.request_timeout_s = 60;
  Hooked s{o};
  RawClient trusted{s.port};
  trusted.send(kControl);
  ASSERT_EQ(trusted.read_until("\"body\"").find("HTTP/1.1 200"), 0u) << trusted.got;
  RawClient idle{s.port}, dribble{s.port};
  dribble.send("GET /hel");
  EXPECT_TRUE(idle.wait_closed());
  EXPECT_TRUE(dribble.wait_closed());
  EXPECT_EQ(dribble.got.find("HTTP/1.1 408"), 0u) << dribble.got;
  // The trusted one idles on (60 s).
  trusted.got.clear();
  trusted.send(kControl);
  EXPECT_EQ(trusted.read_until("\"body\"").find("HTTP/1.1 200"), 0u) << trusted.got;
}

// Issue 24, item 5: four uploads whose check took 35 minutes held every worker. Requests the
// slow hook names have a worker of their own and a bounded queue (then 503).
TEST(HttpServer, SlowRequestsHaveAWorkerOfTheirOwnAndABoundedQueue) {
  HttpServerOptions o;
  o.workers = 1;
  o.slow_workers = 1;
  o.max_slow_queue = 1;
  Hooked s{o};
  const std::string slow = "GET /slow HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer t\r\n\r\n";
  RawClient first{s.port}, second{s.port}, third{s.port};
  first.send(slow);
  ASSERT_TRUE(s.wait_blocked(1));
  second.send(slow);  // waits in the queue
  ASSERT_TRUE(Served::eventually([&] { return s.server->counters().query_requests.load() == 2; }));
  third.send(slow);
  ASSERT_TRUE(third.wait_closed());
  EXPECT_EQ(third.got.find("HTTP/1.1 503"), 0u) << third.got;
  EXPECT_EQ(s.server->counters().refused_slow.load(), 1u);
  RawClient query{s.port};  // the request workers are free
  query.send("GET /hello HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer t\r\n\r\n");
  EXPECT_NE(query.read_until("hi").find("HTTP/1.1 200"), std::string::npos) << query.got;
  s.release();
  EXPECT_NE(first.read_until("slow").find("slow"), std::string::npos);
  EXPECT_NE(second.read_until("slow").find("slow"), std::string::npos);
}

}  // namespace
}  // namespace nxtloop::daemon
