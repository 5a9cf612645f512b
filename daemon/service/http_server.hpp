// SPDX-License-Identifier: GPL-3.0-or-later
// The classroom service's HTTP server: one event-loop thread owns every socket (accept, TLS,
// reading requests, writing responses, keep-alive, event streams, timeouts); a small pool of
// workers runs the routes (cpp-httplib's router and parser, fed from memory) and never
// touches a socket. So:
//   - a long-lived stream (Server-Sent Events) costs the loop a buffer, not a worker: any
//     number up to max_streams are served by the one loop, the next gets 503 + Retry-After;
//   - a client that sends slowly or reads slowly holds nothing but its own buffer, and is cut
//     off after request_timeout_s (408) or write_timeout_s, or when its stream's backlog
//     passes stream_backlog_bytes;
//   - control requests (stop, start, setpoint, gains) are answered by the loop itself through
//     the control hook (HttpHooks::control), with no worker: a stop never waits behind a busy
//     worker, whatever the clients made the workers do. Other POSTs go to the workers ahead
//     of queries (GET); requests the slow hook names (a controller's upload, whose check can
//     take up to its budget) go to a worker of their own (slow_workers), at most
//     max_slow_queue waiting, then 503;
//   - a client cannot take every connection: a connection that has not yet shown a valid
//     token (HttpHooks::authorised) is untrusted, one address holds at most
//     max_connections_per_client of those, and each has untrusted_timeout_s to send each
//     request whole and to stay idle (an IPv6 address counts by its /64); when either limit
//     is reached, the oldest untrusted connection (of that address, or of any) is closed to
//     make room for the new one, so a new connection finds room unless every one has shown
//     the token or holds a worker; a request for the slow lane without the token is refused
//     by the loop (401), so it takes none of that lane's places;
//   - what reaches the router is bounded and plain: header names are tokens, no control
//     character in a header value or the path, Range and If-Range are ignored (renamed before
//     the router sees them: whole answers only, never a multi-range one).
// Requests are HTTP/1.1 (1.0 answered too), keep-alive, bodies by Content-Length or chunked.
#pragma once

#include <httplib.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "protocol/result.hpp"

namespace nxtloop::daemon {

struct HttpServerOptions {
  int workers = 4;
  std::size_t max_streams = 256;
  std::size_t max_connections = 1024;     // past it the oldest untrusted one is closed, or the new one gets 503
  std::size_t max_connections_per_client = 32;  // untrusted ones from one address, the same way
  double untrusted_timeout_s = 2.0;       // before a valid token: each request whole, and idle, within this
  int slow_workers = 1;                   // for the requests the slow hook names
  std::size_t max_slow_queue = 8;         // slow requests waiting for it, past which 503
  double request_timeout_s = 10.0;        // from a request's first byte to its last: else 408
  double idle_timeout_s = 5.0;            // a kept-alive connection with no request
  double write_timeout_s = 10.0;          // a reader that takes no byte for this long is cut off
  std::size_t stream_backlog_bytes = 256 * 1024;  // a stream's unread events, past which it is cut off
  double stream_tick_s = 0.05;            // how often streams are asked for new events
  std::size_t max_head_bytes = 8 * 1024;  // request line and headers: else 431
  std::size_t max_body_bytes = 16 * 1024; // else 413
  std::string tls_cert_file, tls_key_file;  // both, or neither (plain HTTP)
};

// The refusal of a request without the token, whoever answers it (the loop or a route).
inline constexpr const char* kNeedsToken = "this server needs \"Authorization: Bearer <token>\"";

// A request's line and headers, as the loop read them (before any worker sees the request).
struct RequestHead {
  std::string method, target, path;  // path: the target without its query, %XX decoded
  std::string version;               // HTTP/1.1 or HTTP/1.0
  std::vector<std::pair<std::string, std::string>> headers;  // names in lower case
  std::string header(std::string_view lower_name) const;
};

// A long-lived response, polled by the loop every stream_tick_s.
class EventStream {
 public:
  virtual ~EventStream() = default;
  // Appends what is new since the last call (nothing if nothing); false ends the stream.
  virtual bool poll(std::string& out) = 0;
};

// What the service says of a request before it is routed: a stream (status 200 and the
// stream), an error answered by the loop (status and JSON body), or an ordinary request
// (status 0) for the router.
struct StreamOpening {
  int status = 0;
  std::string error_body;
  std::unique_ptr<EventStream> stream;
};

// cpp-httplib's server used as a router only: routes, parser, response writer. The loop
// never lets it listen; workers call process_request on a request held in memory.
class HttpRouter : public httplib::Server {
 public:
  using httplib::Server::process_request;
};

struct HttpCounters {
  std::atomic<std::uint64_t> connections{0}, streams{0};  // open now
  std::atomic<std::uint64_t> refused_streams{0}, refused_connections{0};
  std::atomic<std::uint64_t> timed_out{0}, slow_readers_cut{0};
  std::atomic<std::uint64_t> control_requests{0}, query_requests{0};
  std::atomic<std::uint64_t> loop_wakeups{0};  // returns of the server loop's epoll_wait
  std::atomic<std::uint64_t> loop_answered{0};  // requests the control hook answered (no worker)
  std::atomic<std::uint64_t> evicted{0};        // untrusted connections closed to make room
  std::atomic<std::uint64_t> refused_slow{0};   // slow requests refused: their queue was full
};

// The answer to a request the control hook took: call once, from any thread, with the status
// and the JSON body; a connection gone meanwhile drops it.
using Respond = std::function<void(int status, std::string json_body)>;

// What the service tells the loop, each called on the loop's thread (so: quick, never
// blocking). Every one may be empty.
struct HttpHooks {
  using StreamOpener = std::function<StreamOpening(const RequestHead&)>;
  StreamOpener open_stream;
  // Whether the request shows a valid token (true for every request when there is no token):
  // such a connection is trusted from then on.
  std::function<bool(const RequestHead&)> authorised;
  // A whole request with its body (Content-Length only; a chunked one goes to the router):
  // true if taken, and then `respond` is called once, now or later. Must not block.
  std::function<bool(const RequestHead&, std::string_view body, Respond respond)> control;
  // Requests for the slow lane.
  std::function<bool(const RequestHead&)> slow;
  // Every stream tick while there are connections.
  std::function<void()> tick;
};

class HttpServer {
 public:
  using StreamOpener = std::function<StreamOpening(const RequestHead&)>;
  HttpServer(HttpRouter& router, HttpServerOptions options, StreamOpener opener);
  HttpServer(HttpRouter& router, HttpServerOptions options, HttpHooks hooks);
  ~HttpServer();
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  // Listens (port 0 picks a free one) and loads the TLS certificate if one is configured.
  // Returns the port, or what failed.
  Result<int, std::string> bind(const std::string& host, int port);
  // Runs the loop in the calling thread until stop().
  void serve();
  // From any thread, a signal handler's thread included.
  void stop();
  // After serve() has returned: waits up to `bound` for the workers to finish what they run;
  // false if one is still busy (the caller may then exit without destroying the server).
  bool quiesce(std::chrono::milliseconds bound);

  const HttpCounters& counters() const { return counters_; }
  bool tls() const;

 private:
  HttpCounters counters_;  // before impl_: the loop's teardown still counts
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// What a request's head says of its extent, from the bytes read so far: still incomplete,
// complete at `length` bytes, or an error the loop answers itself (status 400, 405 for a
// method the router does not know, 413, 431). Header lines end in CRLF; a request line is
// METHOD TARGET HTTP/1.x, as the router's parser takes it.
struct RequestExtent {
  bool complete = false;
  std::size_t length = 0;
  std::size_t body_start = 0;  // where the body begins (after the head's empty line)
  bool chunked = false;
  int error_status = 0;
  std::string error;
  RequestHead head;
};
RequestExtent request_extent(std::string_view bytes, std::size_t max_head, std::size_t max_body);

// A whole chunked request's body, its chunks joined (request_extent has checked its framing).
std::string chunked_body(std::string_view request, std::size_t body_start);

}  // namespace nxtloop::daemon
