// SPDX-License-Identifier: GPL-3.0-or-later
#include "daemon/service/http_server.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <openssl/err.h>
#include <openssl/ssl.h>
#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <mutex>
#include <thread>
#include <unordered_map>

#include "protocol/logging.hpp"
#include "protocol/socket_connect.hpp"

namespace nxtloop::daemon {

std::string RequestHead::header(std::string_view lower_name) const {
  for (const auto& [k, v] : headers) {
    if (k == lower_name) return v;
  }
  return {};
}

namespace {

std::string lower(std::string_view s) {
  std::string out{s};
  for (auto& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

std::string percent_decode(std::string_view s) {
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '%' && i + 2 < s.size() && hex_value(s[i + 1]) >= 0 && hex_value(s[i + 2]) >= 0) {
      out += static_cast<char>(hex_value(s[i + 1]) * 16 + hex_value(s[i + 2]));
      i += 2;
    } else {
      out += s[i];
    }
  }
  return out;
}

bool all_digits(std::string_view s) {
  return !s.empty() && s.size() <= 18 && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

// RFC 9110 5.6.2: a header's name is a token.
bool is_tchar(unsigned char c) {
  return std::isalnum(c) != 0 || std::string_view{"!#$%&'*+-.^_`|~"}.find(static_cast<char>(c)) != std::string_view::npos;
}

// A control character (C0 or DEL); `tab_ok` for header values (RFC 9110 5.5: HTAB is whitespace).
bool has_control(std::string_view s, bool tab_ok) {
  return std::any_of(s.begin(), s.end(), [&](char ch) {
    const auto c = static_cast<unsigned char>(ch);
    return (c < 0x20 && !(tab_ok && c == '\t')) || c == 0x7f;
  });
}

RequestExtent fail(int status, std::string why) {
  RequestExtent x;
  x.error_status = status;
  x.error = std::move(why);
  return x;
}

// At most this many chunks a body: the loop looks at a chunked body again as its lines come,
// so a body of 1-byte chunks would cost it a pass over the head and every chunk at each.
constexpr std::size_t kMostChunks = 64;

// Where a chunked body ends (RFC 9112 7.1), from `at`: its length, 0 if incomplete, or an
// error. Trailer fields are refused: the router would read them as headers (a Range among
// them), and no client of this API sends any.
RequestExtent chunked_extent(std::string_view b, std::size_t at, std::size_t max_body) {
  std::size_t body = 0;
  for (std::size_t chunks = 0;; ++chunks) {
    if (chunks > kMostChunks) return fail(400, fmt::format("a chunked body of more than {} chunks", kMostChunks));
    const auto eol = b.find("\r\n", at);
    if (eol == std::string_view::npos) {
      if (b.size() - at > 64) return fail(400, "a chunk size line over 64 bytes");
      return {};
    }
    auto size_text = b.substr(at, eol - at);
    if (const auto semi = size_text.find(';'); semi != std::string_view::npos) size_text = size_text.substr(0, semi);
    size_text = trim(size_text);
    if (size_text.empty() || size_text.size() > 8) return fail(400, "a bad chunk size");
    std::size_t size = 0;
    for (char c : size_text) {
      const int h = hex_value(c);
      if (h < 0) return fail(400, "a bad chunk size");
      size = size * 16 + static_cast<std::size_t>(h);
    }
    at = eol + 2;
    if (size == 0) {
      // No trailer fields: the empty line at once.
      if (b.size() < at + 2) return {};
      if (b.substr(at, 2) != "\r\n") return fail(400, "trailer fields after a chunked body are not accepted");
      at += 2;
      RequestExtent x;
      x.complete = true;
      x.length = at;
      return x;
    }
    body += size;
    if (body > max_body) return fail(413, fmt::format("request body over {} KiB", max_body / 1024));
    if (b.size() < at + size + 2) return {};
    if (b.substr(at + size, 2) != "\r\n") return fail(400, "a chunk not followed by CRLF");
    at += size + 2;
  }
}

}  // namespace

std::string chunked_body(std::string_view request, std::size_t body_start) {
  std::string body;
  std::size_t at = body_start;
  for (;;) {
    const auto eol = request.find("\r\n", at);
    if (eol == std::string_view::npos) return body;
    std::size_t size = 0;
    auto line = trim(request.substr(at, eol - at));
    for (char c : line) {
      const int h = hex_value(c);
      if (h < 0) break;  // ';' (an extension): request_extent checked the rest
      size = size * 16 + static_cast<std::size_t>(h);
    }
    if (size == 0 || eol + 2 + size > request.size()) return body;
    body.append(request.substr(eol + 2, size));
    at = eol + 2 + size + 2;
  }
}

RequestExtent request_extent(std::string_view b, std::size_t max_head, std::size_t max_body) {
  const auto crlf = b.find("\r\n\r\n");
  const auto lf = b.find("\n\n");
  std::size_t end = std::string_view::npos, sep = 0;
  if (crlf != std::string_view::npos && (lf == std::string_view::npos || crlf < lf)) {
    end = crlf, sep = 4;
  } else if (lf != std::string_view::npos) {
    return fail(400, "header lines end in CRLF");
  }
  if (end == std::string_view::npos) {
    if (b.size() > max_head) return fail(431, fmt::format("request line and headers over {} KiB", max_head / 1024));
    return {};
  }
  if (end > max_head) return fail(431, fmt::format("request line and headers over {} KiB", max_head / 1024));
  RequestExtent x;
  const std::string_view head = b.substr(0, end);
  std::size_t pos = 0;
  bool first = true;
  std::string content_length, transfer_encoding;
  int lengths = 0;
  while (pos <= head.size()) {
    auto nl = head.find('\n', pos);
    if (nl == std::string_view::npos) nl = head.size();
    std::string_view line = head.substr(pos, nl - pos);
    // Every line ends in CRLF (the last one's CR is the head's terminator's).
    if (nl < head.size() && (line.empty() || line.back() != '\r')) return fail(400, "header lines end in CRLF");
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    pos = nl + 1;
    if (first) {
      first = false;
      const auto sp1 = line.find(' ');
      const auto sp2 = sp1 == std::string_view::npos ? sp1 : line.find(' ', sp1 + 1);
      if (sp1 == std::string_view::npos || sp2 == std::string_view::npos || sp1 == 0 || sp2 == sp1 + 1 ||
          line.substr(sp2 + 1).rfind("HTTP/", 0) != 0) {
        return fail(400, "a malformed request line");
      }
      x.head.method = std::string{line.substr(0, sp1)};
      x.head.target = std::string{line.substr(sp1 + 1, sp2 - sp1 - 1)};
      const auto version = line.substr(sp2 + 1);
      if (version != "HTTP/1.1" && version != "HTTP/1.0") return fail(400, "HTTP/1.1 or HTTP/1.0 only");
      x.head.version = std::string{version};
      if (has_control(x.head.target, false)) return fail(400, "a control character in the request target");
      if (x.head.target.front() == '?') return fail(400, "a request target without a path");
      // The methods the router knows (cpp-httplib's request line); any other is refused here.
      static const std::string_view known[] = {"GET", "HEAD", "POST", "PUT", "DELETE", "OPTIONS", "PATCH", "TRACE"};
      if (std::find(std::begin(known), std::end(known), x.head.method) == std::end(known)) {
        return fail(405, fmt::format("this server takes GET, HEAD and POST, not {}", x.head.method));
      }
      x.head.path = percent_decode(x.head.target.substr(0, x.head.target.find('?')));
      // %00 and the like: a path names a file or a robot, and neither holds one.
      if (has_control(x.head.path, false)) return fail(400, "a control character in the path");
      continue;
    }
    if (line.empty()) continue;
    if (line.front() == ' ' || line.front() == '\t') return fail(400, "folded header lines are not accepted");
    const auto colon = line.find(':');
    if (colon == std::string_view::npos || colon == 0) return fail(400, "a header line without a name");
    if (line[colon - 1] == ' ' || line[colon - 1] == '\t') return fail(400, "whitespace before a header's colon");
    const auto raw_name = line.substr(0, colon);
    if (!std::all_of(raw_name.begin(), raw_name.end(), [](char c) { return is_tchar(static_cast<unsigned char>(c)); })) {
      return fail(400, "a header name that is not a token (a control character, a space or a separator in it)");
    }
    auto name = lower(raw_name);
    auto value = std::string{trim(line.substr(colon + 1))};
    if (has_control(value, true)) return fail(400, "a control character in a header's value");
    if (name == "content-length") {
      if (lengths++ > 0 && value != content_length) return fail(400, "two different Content-Length headers");
      content_length = value;
    } else if (name == "transfer-encoding") {
      if (!transfer_encoding.empty()) return fail(400, "two Transfer-Encoding headers");
      transfer_encoding = lower(value);
    }
    x.head.headers.emplace_back(std::move(name), std::move(value));
  }
  const std::size_t body_start = end + sep;
  if (!transfer_encoding.empty()) {
    if (lengths > 0) return fail(400, "both Content-Length and Transfer-Encoding");
    if (transfer_encoding != "chunked") return fail(400, "Transfer-Encoding other than chunked");
    auto c = chunked_extent(b, body_start, max_body);
    c.head = std::move(x.head);
    c.body_start = body_start;
    c.chunked = true;
    return c;
  }
  std::size_t length = 0;
  if (lengths > 0) {
    if (!all_digits(content_length)) return fail(400, "a bad Content-Length");
    length = std::stoull(content_length);
    if (length > max_body) return fail(413, fmt::format("request body over {} KiB", max_body / 1024));
  }
  x.body_start = body_start;
  x.length = body_start + length;
  x.complete = b.size() >= x.length;
  return x;
}

namespace {

using Clock = std::chrono::steady_clock;

const char* reason(int status) {
  switch (status) {
    case 200: return "OK";
    case 400: return "Bad Request";
    case 401: return "Unauthorized";
    case 404: return "Not Found";
    case 408: return "Request Timeout";
    case 405: return "Method Not Allowed";
    case 413: return "Payload Too Large";
    case 431: return "Request Header Fields Too Large";
    case 503: return "Service Unavailable";
    default: return "Error";
  }
}

std::string json_error(const std::string& message) {
  return nlohmann::json{{"error", message}}.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

// A response the loop writes itself (errors before routing); the connection then closes.
std::string loop_response(int status, const std::string& body, const std::string& extra_headers = {}) {
  return fmt::format("HTTP/1.1 {} {}\r\nContent-Type: application/json\r\nContent-Length: {}\r\n{}Connection: close\r\n\r\n{}",
                     status, reason(status), body.size(), extra_headers, body);
}

// A control hook's answer: kept alive unless the client asked otherwise.
std::string control_response(int status, const std::string& body, bool close) {
  return fmt::format("HTTP/1.1 {} {}\r\nContent-Type: application/json\r\nContent-Length: {}\r\n{}\r\n{}", status,
                     reason(status), body.size(), close ? "Connection: close\r\n" : "", body);
}

bool wants_close(const RequestHead& head) {
  std::string connection = head.header("connection");
  for (auto& ch : connection) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  if (head.version == "HTTP/1.0") return connection.find("keep-alive") == std::string::npos;
  return connection.find("close") != std::string::npos;
}

// The request, as a stream cpp-httplib's parser reads from and its writer writes into.
class MemoryStream final : public httplib::Stream {
 public:
  MemoryStream(std::string_view in, std::string& out, const std::string& ip, int port, int fd)
      : in_(in), out_(out), ip_(ip), port_(port), fd_(fd) {}
  bool is_readable() const override { return at_ < in_.size(); }
  bool is_writable() const override { return true; }
  ssize_t read(char* ptr, size_t size) override {
    const auto n = std::min(size, in_.size() - at_);
    std::memcpy(ptr, in_.data() + at_, n);
    at_ += n;
    return static_cast<ssize_t>(n);
  }
  ssize_t write(const char* ptr, size_t size) override {
    out_.append(ptr, size);
    return static_cast<ssize_t>(size);
  }
  void get_remote_ip_and_port(std::string& ip, int& port) const override { ip = ip_, port = port_; }
  void get_local_ip_and_port(std::string& ip, int& port) const override { ip.clear(), port = 0; }
  socket_t socket() const override { return fd_; }

 private:
  std::string_view in_;
  std::size_t at_ = 0;
  std::string& out_;
  const std::string& ip_;
  int port_;
  int fd_;
};

enum class State { Reading, Working, Responding, Streaming };

struct Connection {
  int fd = -1;
  std::uint64_t id = 0;
  SSL* ssl = nullptr;
  std::string ip;
  std::string client;  // what its address counts under (client_key)
  int port = 0;
  State state = State::Reading;
  std::string in, out;
  std::size_t out_at = 0;
  bool close_after_write = false;
  bool tls_read_wants_write = false, tls_write_wants_read = false, tls_failed = false;
  bool peer_closed = false;  // the client half-closed after its request: answer it, then close
  bool trusted = false;      // a request of it showed a valid token (HttpHooks::authorised)
  // What is known of the request being read, so that each read looks at its new bytes only
  // (a head sent a byte at a time would otherwise be parsed again at every byte): the bytes
  // already searched for the head's end, and once the head is read, the request's length.
  std::size_t scanned = 0, need = 0;
  bool chunked_pending = false;  // the head is read, a chunked body is not whole yet
  Clock::time_point accepted{}, request_began{}, last_progress{};
  std::unique_ptr<EventStream> stream;
  std::uint32_t interest = 0;
  bool counted_stream = false;
  std::size_t pending() const { return out.size() - out_at; }
};

struct Job {
  std::uint64_t id;
  int fd;
  std::string request;
  std::string ip;
  int port;
};

// What a connection's address counts under for max_connections_per_client: an IPv4 address
// (or one mapped into IPv6) as it is, an IPv6 address by its /64 (one host holds a /64, and
// would otherwise be any number of clients).
std::string client_key(const sockaddr_storage& a, const std::string& ip) {
  if (a.ss_family != AF_INET6) return ip;
  const auto& v6 = reinterpret_cast<const sockaddr_in6&>(a).sin6_addr;
  if (IN6_IS_ADDR_V4MAPPED(&v6)) return ip;
  std::string key;
  for (int i = 0; i < 8; ++i) key += fmt::format("{:02x}", v6.s6_addr[i]);
  return key + "::/64";
}

// Whether a request's head may end in `in` at or after `from` - 2: an empty line (CRLF CRLF,
// or a bare LF's, which request_extent refuses).
bool head_may_end(std::string_view in, std::size_t from) {
  for (std::size_t i = in.find('\n', from >= 2 ? from - 2 : 0); i != std::string_view::npos; i = in.find('\n', i + 1)) {
    if (i + 1 < in.size() && in[i + 1] == '\n') return true;
    if (i + 2 < in.size() && in[i + 1] == '\r' && in[i + 2] == '\n') return true;
  }
  return false;
}

// Range and If-Range renamed in a request's head (same length: the bytes after them stay
// where they are), so that the router answers whole: cpp-httplib builds a multi-range
// answer in memory, range by range (2 500 ranges of a 345 KB file: 864 MB). RFC 9110 14.2
// lets a server ignore Range.
void ignore_ranges(std::string& request, std::size_t body_start) {
  std::size_t at = request.find("\r\n");
  // Header lines start after the request line's CRLF and before the empty line's.
  while (at != std::string::npos && at + 4 < body_start) {
    const std::size_t line = at + 2;
    for (std::string_view name : {"range:", "if-range:"}) {
      if (line + name.size() > request.size()) continue;
      bool same = true;
      for (std::size_t i = 0; i < name.size() && same; ++i) {
        same = std::tolower(static_cast<unsigned char>(request[line + i])) == name[i];
      }
      if (same) request.replace(line, 2, "x-");  // "x-nge:", "x--range:": headers nobody reads
    }
    at = request.find("\r\n", line);
  }
}

struct Done {
  std::uint64_t id;
  int fd;
  std::string response;
  bool close;
};

}  // namespace

struct HttpServer::Impl {
  HttpServer& self;
  HttpRouter& router;
  HttpServerOptions opt;
  HttpHooks hooks;
  int listen_fd = -1, epoll_fd = -1, wake_fd = -1;
  SSL_CTX* tls = nullptr;
  std::unordered_map<int, std::unique_ptr<Connection>> conns;
  // Each address's open connections that have not shown a valid token (one that has is a
  // teacher's or a dashboard's: its address may hold any number, up to max_connections).
  std::unordered_map<std::string, std::size_t> per_client;
  void forget_untrusted(const Connection& c) {
    if (auto it = per_client.find(c.client); it != per_client.end() && --it->second == 0) per_client.erase(it);
  }
  std::uint64_t next_id = 1;
  std::atomic<bool> stopping{false};

  // The workers' queues: control first; the slow lane has workers of its own.
  std::mutex jobs_mutex;
  std::condition_variable jobs_cv, slow_cv;
  std::deque<Job> control, queries, slow;
  bool workers_quit = false;
  std::vector<std::thread> workers;
  std::atomic<int> busy{0};  // workers running a request now
  std::mutex done_mutex;
  std::vector<Done> done;

  Impl(HttpServer& s, HttpRouter& r, HttpServerOptions o, HttpHooks h)
      : self(s), router(r), opt(std::move(o)), hooks(std::move(h)) {
    poster->impl = this;
  }

  ~Impl() {
    {
      std::lock_guard lock{poster->mutex};
      poster->impl = nullptr;
    }
    {
      std::lock_guard lock{jobs_mutex};
      workers_quit = true;
    }
    jobs_cv.notify_all();
    slow_cv.notify_all();
    for (auto& w : workers) w.join();
    for (auto& [fd, c] : conns) drop(*c, false);
    conns.clear();
    for (int fd : {listen_fd, epoll_fd, wake_fd}) {
      if (fd >= 0) ::close(fd);
    }
    if (tls) SSL_CTX_free(tls);
  }

  void wake() const {
    const std::uint64_t one = 1;
    [[maybe_unused]] auto n = ::write(wake_fd, &one, sizeof one);
  }

  void worker(bool slow_lane) {
    for (;;) {
      Job job;
      {
        std::unique_lock lock{jobs_mutex};
        if (slow_lane) {
          slow_cv.wait(lock, [&] { return workers_quit || !slow.empty(); });
        } else {
          jobs_cv.wait(lock, [&] { return workers_quit || !control.empty() || !queries.empty(); });
        }
        if (workers_quit) return;
        auto& q = slow_lane ? slow : control.empty() ? queries : control;
        job = std::move(q.front());
        q.pop_front();
        ++busy;
      }
      Done d{job.id, job.fd, {}, false};
      MemoryStream strm{job.request, d.response, job.ip, job.port, job.fd};
      bool closed = false;
      const bool kept = router.process_request(strm, false, closed, nullptr);
      d.close = closed || !kept;
      {
        std::lock_guard lock{done_mutex};
        done.push_back(std::move(d));
      }
      --busy;
      wake();
    }
  }

  // An answer from any thread (the control hook's), for connection `id` on `fd`.
  void post(std::uint64_t id, int fd, std::string response, bool close) {
    {
      std::lock_guard lock{done_mutex};
      done.push_back(Done{id, fd, std::move(response), close});
    }
    wake();
  }
  // What a Respond holds: it may be called after the server is gone (a robot's run that ends
  // after the service), and then does nothing.
  struct Poster {
    std::mutex mutex;
    Impl* impl = nullptr;
    void post(std::uint64_t id, int fd, std::string response, bool close) {
      std::lock_guard lock{mutex};
      if (impl != nullptr) impl->post(id, fd, std::move(response), close);
    }
  };
  std::shared_ptr<Poster> poster = std::make_shared<Poster>();

  // ---- socket I/O, plain or TLS: >0 bytes, 0 the peer closed, -1 would block, -2 failed.
  ssize_t io_read(Connection& c, char* buf, std::size_t n) {
    if (!c.ssl) {
      const auto r = ::recv(c.fd, buf, n, 0);
      if (r >= 0) return r;
      return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR ? -1 : -2;
    }
    c.tls_read_wants_write = false;
    ERR_clear_error();  // OpenSSL's error queue is per thread: another connection's entry must not be read as ours
    const int r = SSL_read(c.ssl, buf, static_cast<int>(n));
    if (r > 0) return r;
    switch (SSL_get_error(c.ssl, r)) {
      case SSL_ERROR_WANT_READ: return -1;
      case SSL_ERROR_WANT_WRITE: c.tls_read_wants_write = true; return -1;
      case SSL_ERROR_ZERO_RETURN: return 0;
      default: ERR_clear_error(); c.tls_failed = true; return -2;
    }
  }
  ssize_t io_write(Connection& c, const char* buf, std::size_t n) {
    if (!c.ssl) {
      const auto r = ::send(c.fd, buf, n, MSG_NOSIGNAL);
      if (r >= 0) return r;
      return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR ? -1 : -2;
    }
    c.tls_write_wants_read = false;
    ERR_clear_error();
    const int r = SSL_write(c.ssl, buf, static_cast<int>(n));
    if (r > 0) return r;
    switch (SSL_get_error(c.ssl, r)) {
      case SSL_ERROR_WANT_WRITE: return -1;
      case SSL_ERROR_WANT_READ: c.tls_write_wants_read = true; return -1;
      default: ERR_clear_error(); c.tls_failed = true; return -2;
    }
  }

  void set_interest(Connection& c) {
    std::uint32_t want = 0;
    if (c.state == State::Working) c.tls_read_wants_write = c.tls_write_wants_read = false;
    if (c.state == State::Reading || c.state == State::Streaming || c.tls_write_wants_read) want |= EPOLLIN;
    if (c.pending() > 0 || c.tls_read_wants_write) want |= EPOLLOUT;
    if (want == c.interest) return;
    epoll_event ev{};
    ev.events = want;
    ev.data.fd = c.fd;
    ::epoll_ctl(epoll_fd, EPOLL_CTL_MOD, c.fd, &ev);
    c.interest = want;
  }

  void drop(Connection& c, bool count = true) {
    if (c.counted_stream) self.counters_.streams.fetch_sub(1, std::memory_order_relaxed);
    if (count) self.counters_.connections.fetch_sub(1, std::memory_order_relaxed);
    if (!c.trusted) forget_untrusted(c);
    c.stream.reset();
    if (c.ssl) {
      // One close_notify, not waited for, and only on a session that is up and sound.
      if (!c.tls_failed && SSL_is_init_finished(c.ssl)) SSL_shutdown(c.ssl);
      ERR_clear_error();
      SSL_free(c.ssl);
    }
    if (listen_paused) resume_accepting();
    ::epoll_ctl(epoll_fd, EPOLL_CTL_DEL, c.fd, nullptr);
    ::close(c.fd);
  }
  void close_conn(int fd) {
    auto it = conns.find(fd);
    if (it == conns.end()) return;
    drop(*it->second);
    conns.erase(it);
  }

  // Writes what is pending; false if the connection failed.
  bool flush(Connection& c) {
    while (c.pending() > 0) {
      const auto n = io_write(c, c.out.data() + c.out_at, c.pending());
      if (n == -1) break;
      if (n <= 0) return false;
      c.out_at += static_cast<std::size_t>(n);
      c.last_progress = Clock::now();
    }
    if (c.pending() == 0) {
      c.out.clear();
      c.out_at = 0;
    } else if (c.out_at > (64u << 10)) {
      c.out.erase(0, c.out_at);
      c.out_at = 0;
    }
    return true;
  }

  // Reads what has arrived; false if the peer closed or failed.
  bool fill(Connection& c) {
    char buf[16384];
    for (;;) {
      const auto n = io_read(c, buf, sizeof buf);
      if (n == -1) return true;
      if (n == 0 && c.state == State::Reading && !c.in.empty()) {
        // Half-closed after a request (shutdown(SHUT_WR), nc -N): answered, then closed.
        c.peer_closed = true;
        return true;
      }
      if (n <= 0) return false;
      if (c.state == State::Streaming) {
        // A stream's client has nothing more to say: what it sends is read and dropped,
        // so that its hanging up is seen.
        continue;
      }
      if (c.in.empty()) c.request_began = Clock::now();
      c.in.append(buf, static_cast<std::size_t>(n));
      // More than a whole request's limits without its end: refused (a chunked body's
      // trailers, or pipelined requests nobody reads the answers of).
      if (c.in.size() > opt.max_head_bytes + opt.max_body_bytes + 65536) {
        answer_and_close(c, 413, json_error("a request over the size limits"));
        return true;
      }
    }
  }

  void answer_and_close(Connection& c, int status, const std::string& body, const std::string& headers = {}) {
    c.out += loop_response(status, body, headers);
    c.close_after_write = true;
    c.state = State::Responding;
    c.in.clear();
  }

  // Looks at the bytes read for a whole request, and sends it on.
  void dispatch(Connection& c) {
    while (c.state == State::Reading && !c.in.empty()) {
      // Empty lines before a request line are ignored (RFC 9112 2.2).
      const auto start = c.in.find_first_not_of("\r\n");
      if (start == std::string::npos) {
        c.in.clear();
        return;
      }
      if (start > 0) c.in.erase(0, start), c.scanned = 0;
      if (c.need > 0 && c.in.size() < c.need) return;
      if (c.chunked_pending) {
        // A chunk's line can end only with a new LF: until one comes, nothing to look at.
        if (c.in.find('\n', c.scanned) == std::string::npos) {
          c.scanned = c.in.size();
          return;
        }
      } else if (c.need == 0 && c.in.size() <= opt.max_head_bytes && !head_may_end(c.in, c.scanned)) {
        c.scanned = c.in.size();
        return;
      }
      auto x = request_extent(c.in, opt.max_head_bytes, opt.max_body_bytes);
      if (x.error_status != 0) {
        return answer_and_close(c, x.error_status, json_error(x.error),
                                x.error_status == 405 ? "Allow: GET, HEAD, POST\r\n" : "");
      }
      if (!x.complete) {
        if (x.body_start > 0 && !x.chunked) c.need = x.length;
        if (x.chunked) c.chunked_pending = true, c.scanned = c.in.size();
        return;
      }
      c.scanned = c.need = 0;  // what follows this request is the next one's
      c.chunked_pending = false;
      const bool authorised = c.trusted ? !hooks.authorised || hooks.authorised(x.head) : hooks.authorised(x.head);
      if (!c.trusted && authorised) {
        c.trusted = true;
        forget_untrusted(c);
      }
      auto opening = hooks.open_stream ? hooks.open_stream(x.head) : StreamOpening{};
      if (opening.status != 0 && opening.status != 200) {
        c.out += loop_response(opening.status, opening.error_body);
        c.close_after_write = true;
        c.state = State::Responding;
        c.in.clear();
        return;
      }
      if (opening.status == 200) {
        if (self.counters_.streams.load() >= opt.max_streams) {
          self.counters_.refused_streams.fetch_add(1, std::memory_order_relaxed);
          return answer_and_close(c, 503,
                                  json_error(fmt::format("{} telemetry streams are open, the most this server holds; "
                                                         "try again later",
                                                         opt.max_streams)),
                                  "Retry-After: 5\r\n");
        }
        self.counters_.streams.fetch_add(1, std::memory_order_relaxed);
        c.counted_stream = true;
        c.stream = std::move(opening.stream);
        c.state = State::Streaming;
        c.in.clear();
        // The body runs until the connection closes (no length, no chunks): what
        // EventSource reads, and what any HTTP/1.1 client reads to the end.
        c.out += "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-cache\r\n"
                 "X-Accel-Buffering: no\r\nConnection: close\r\n\r\n";
        if (!c.stream->poll(c.out)) c.close_after_write = true;
        return;
      }
      const bool is_control = x.head.method == "POST";
      (is_control ? self.counters_.control_requests : self.counters_.query_requests)
          .fetch_add(1, std::memory_order_relaxed);
      if (is_control && hooks.control) {
        // Answered without a worker: the hook answers now or later, from any thread (through
        // the poster, which outlives the server if it must).
        const auto id = c.id;
        const int fd = c.fd;
        const bool close = wants_close(x.head);
        std::string dechunked;
        if (x.chunked) dechunked = chunked_body(c.in, x.body_start);
        const std::string_view body =
            x.chunked ? std::string_view{dechunked} : std::string_view{c.in}.substr(x.body_start, x.length - x.body_start);
        auto answered = std::make_shared<std::atomic<bool>>(false);
        Respond respond = [poster = poster, id, fd, close, answered](int status, std::string json_body) {
          if (answered->exchange(true)) return;
          poster->post(id, fd, control_response(status, json_body, close), close);
        };
        if (hooks.control(x.head, body, std::move(respond))) {
          self.counters_.loop_answered.fetch_add(1, std::memory_order_relaxed);
          c.in.erase(0, x.length);
          c.request_began = Clock::now();
          c.state = State::Working;
          return;
        }
      }
      Job job{c.id, c.fd, c.in.substr(0, x.length), c.ip, c.port};
      ignore_ranges(job.request, x.body_start);
      c.in.erase(0, x.length);
      c.request_began = Clock::now();
      const bool is_slow = hooks.slow && hooks.slow(x.head);
      if (is_slow && !authorised) {
        // Refused here: a client without the token must not take the slow lane's places.
        return answer_and_close(c, 401, json_error(kNeedsToken));
      }
      {
        std::lock_guard lock{jobs_mutex};
        if (is_slow && slow.size() >= opt.max_slow_queue) {
          self.counters_.refused_slow.fetch_add(1, std::memory_order_relaxed);
          return answer_and_close(c, 503,
                                  json_error(fmt::format("{} uploads are waiting to be checked, the most this server "
                                                         "queues; try again later",
                                                         opt.max_slow_queue)),
                                  "Retry-After: 5\r\n");
        }
        c.state = State::Working;
        (is_slow ? slow : is_control ? control : queries).push_back(std::move(job));
      }
      (is_slow ? slow_cv : jobs_cv).notify_one();
    }
  }

  // Everything a connection can do now; false: close it.
  bool pump(Connection& c) {
    if (!flush(c)) return false;
    if (c.state == State::Reading || c.state == State::Streaming) {
      const bool open = fill(c);
      if (!open) return false;
    }
    if (c.state == State::Responding && c.pending() == 0) {
      if (c.close_after_write) return false;
      c.state = State::Reading;
      c.last_progress = Clock::now();
    }
    if (c.state == State::Reading) dispatch(c);
    if (c.peer_closed) {
      if (c.state == State::Reading) return false;  // nothing whole to answer
      c.close_after_write = true;
    }
    if (!flush(c)) return false;
    if (c.state == State::Responding && c.pending() == 0 && c.close_after_write) return false;
    if (c.state == State::Streaming && c.pending() == 0 && c.close_after_write) return false;
    set_interest(c);
    return true;
  }

  void accept_all() {
    for (;;) {
      sockaddr_storage addr{};
      socklen_t len = sizeof addr;
      const int fd = ::accept4(listen_fd, reinterpret_cast<sockaddr*>(&addr), &len, SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (fd < 0) {
        // Out of descriptors: the listening socket stays readable, so it leaves the loop's
        // interest until a connection closes (or a tick), instead of waking it for nothing.
        if (errno == EMFILE || errno == ENFILE) pause_accepting();
        return;  // else EAGAIN, or a connection gone before it was taken
      }
      char host[NI_MAXHOST] = "", serv[NI_MAXSERV] = "";
      std::string ip;
      int port = 0;
      if (::getnameinfo(reinterpret_cast<sockaddr*>(&addr), len, host, sizeof host, serv, sizeof serv,
                        NI_NUMERICHOST | NI_NUMERICSERV) == 0) {
        ip = host;
        port = std::atoi(serv);
      }
      // Room for the new connection: past a limit, the oldest connection that has not shown
      // a token (of this address at its own limit, of any address at the server's) is closed;
      // with none to close, the new one is refused.
      const std::string client = client_key(addr, ip);
      const auto counted = per_client.find(client);
      const bool client_full = counted != per_client.end() && counted->second >= opt.max_connections_per_client;
      const bool server_full = conns.size() >= opt.max_connections;
      if ((client_full || server_full) && !evict_oldest_untrusted(client_full ? &client : nullptr)) {
        self.counters_.refused_connections.fetch_add(1, std::memory_order_relaxed);
        const auto r = loop_response(
            503, json_error(client_full ? "too many connections from this address" : "too many connections"),
            "Retry-After: 5\r\n");
        [[maybe_unused]] auto n = ::send(fd, r.data(), r.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
        ::close(fd);
        continue;
      }
      const int one = 1;
      ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
      auto c = std::make_unique<Connection>();
      c->fd = fd;
      c->id = next_id++;
      c->ip = std::move(ip);
      c->client = client;
      c->port = port;
      c->trusted = !hooks.authorised;  // no authorised hook (a bare server, the tests): every connection is trusted
      if (!c->trusted) ++per_client[c->client];
      c->accepted = c->last_progress = c->request_began = Clock::now();
      if (tls) {
        c->ssl = SSL_new(tls);
        SSL_set_fd(c->ssl, fd);
        SSL_set_accept_state(c->ssl);
        SSL_set_mode(c->ssl, SSL_MODE_ENABLE_PARTIAL_WRITE | SSL_MODE_ACCEPT_MOVING_WRITE_BUFFER);
      }
      epoll_event ev{};
      ev.events = EPOLLIN;
      ev.data.fd = fd;
      c->interest = EPOLLIN;
      ::epoll_ctl(epoll_fd, EPOLL_CTL_ADD, fd, &ev);
      self.counters_.connections.fetch_add(1, std::memory_order_relaxed);
      conns.emplace(fd, std::move(c));
    }
  }

  // Closes the oldest connection that has not shown a valid token and holds no worker (of
  // client `client`, or of any when null); false if there is none.
  bool evict_oldest_untrusted(const std::string* client) {
    Connection* oldest = nullptr;
    for (auto& [fd, c] : conns) {
      if (c->trusted || c->state == State::Working || (client != nullptr && c->client != *client)) continue;
      if (oldest == nullptr || c->id < oldest->id) oldest = c.get();
    }
    if (oldest == nullptr) return false;
    self.counters_.evicted.fetch_add(1, std::memory_order_relaxed);
    close_conn(oldest->fd);
    return true;
  }

  bool listen_paused = false;
  void pause_accepting() {
    if (listen_paused) return;
    ::epoll_ctl(epoll_fd, EPOLL_CTL_DEL, listen_fd, nullptr);
    listen_paused = true;
    logging::get("daemon.http")->warn("out of file descriptors: new connections wait");
  }
  void resume_accepting() {
    epoll_event ev{};
    ev.events = EPOLLIN;
    ev.data.fd = listen_fd;
    ::epoll_ctl(epoll_fd, EPOLL_CTL_ADD, listen_fd, &ev);
    listen_paused = false;
  }

  void take_done() {
    std::vector<Done> finished;
    {
      std::lock_guard lock{done_mutex};
      finished.swap(done);
    }
    for (auto& d : finished) {
      auto it = conns.find(d.fd);
      if (it == conns.end() || it->second->id != d.id) continue;
      auto& c = *it->second;
      c.out += d.response;
      c.close_after_write = d.close || c.peer_closed;
      c.state = State::Responding;
      c.last_progress = Clock::now();
      if (!pump(c)) close_conn(c.fd);
    }
  }

  void tick() {
    if (listen_paused) resume_accepting();
    const auto now = Clock::now();
    const auto secs = [](double s) { return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s)); };
    std::vector<int> gone;
    for (auto& [fd, cp] : conns) {
      auto& c = *cp;
      // Before a valid token, a shorter deadline: a client holding connections open without
      // one (idle, or a byte at a time) holds each for at most untrusted_timeout_s.
      const double request_timeout = c.trusted ? opt.request_timeout_s : std::min(opt.request_timeout_s, opt.untrusted_timeout_s);
      const double idle_timeout = c.trusted ? opt.idle_timeout_s : std::min(opt.idle_timeout_s, opt.untrusted_timeout_s);
      if (c.state == State::Streaming && !c.close_after_write) {
        if (c.pending() > opt.stream_backlog_bytes) {
          self.counters_.slow_readers_cut.fetch_add(1, std::memory_order_relaxed);
          gone.push_back(fd);
          continue;
        }
        const auto before = c.pending();
        if (!c.stream->poll(c.out)) c.close_after_write = true;
        if (c.pending() != before && before == 0) c.last_progress = now;
        if (!pump(c)) {
          gone.push_back(fd);
          continue;
        }
      }
      if (c.pending() > 0 && now - c.last_progress > secs(opt.write_timeout_s)) {
        self.counters_.slow_readers_cut.fetch_add(1, std::memory_order_relaxed);
        gone.push_back(fd);
      } else if (c.state == State::Reading && !c.in.empty() && now - c.request_began > secs(request_timeout)) {
        self.counters_.timed_out.fetch_add(1, std::memory_order_relaxed);
        answer_and_close(c, 408, json_error(fmt::format("the request did not arrive within {} s", request_timeout)));
        if (!pump(c)) gone.push_back(fd);
      } else if (c.state == State::Reading && c.in.empty() && now - c.last_progress > secs(idle_timeout)) {
        gone.push_back(fd);
      }
    }
    for (int fd : gone) close_conn(fd);
    if (hooks.tick) hooks.tick();
  }

  void loop() {
    epoll_event events[64];
    auto next_tick = Clock::now();
    while (!stopping.load()) {
      const auto now = Clock::now();
      if (now >= next_tick) {
        tick();
        next_tick = now + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(opt.stream_tick_s));
      }
      // The tick serves the streams, the connections' timeouts and a paused accept: with
      // none of them the loop sleeps until a connection or a wake-up comes (an idle daemon
      // woke 20 times a second for nothing), and ticks at once when one does.
      const bool nothing_to_tick = conns.empty() && !listen_paused;
      const auto wait_ms = nothing_to_tick ? -1L
                                           : std::max<long>(0, static_cast<long>(std::chrono::ceil<std::chrono::milliseconds>(
                                                                   next_tick - Clock::now()).count()));
      const int n = ::epoll_wait(epoll_fd, events, 64, static_cast<int>(wait_ms));
      self.counters_.loop_wakeups.fetch_add(1, std::memory_order_relaxed);
      if (nothing_to_tick) next_tick = Clock::now();
      for (int i = 0; i < n; ++i) {
        const int fd = events[i].data.fd;
        if (fd == listen_fd) {
          accept_all();
        } else if (fd == wake_fd) {
          std::uint64_t v;
          [[maybe_unused]] auto r = ::read(wake_fd, &v, sizeof v);
          take_done();
        } else if (auto it = conns.find(fd); it != conns.end()) {
          // An error or a reset is reported whatever the interest (level-triggered): a
          // connection a worker holds is closed now (its answer is dropped by its id).
          const bool broken = (events[i].events & (EPOLLERR | EPOLLHUP)) != 0 && it->second->state == State::Working;
          if (broken || !pump(*it->second)) close_conn(fd);
        }
      }
    }
  }
};

HttpServer::HttpServer(HttpRouter& router, HttpServerOptions options, StreamOpener opener)
    : HttpServer(router, std::move(options), HttpHooks{std::move(opener), {}, {}, {}, {}}) {}

HttpServer::HttpServer(HttpRouter& router, HttpServerOptions options, HttpHooks hooks)
    : impl_(std::make_unique<Impl>(*this, router, std::move(options), std::move(hooks))) {}

bool HttpServer::quiesce(std::chrono::milliseconds bound) {
  auto& m = *impl_;
  {
    std::lock_guard lock{m.jobs_mutex};
    m.control.clear(), m.queries.clear(), m.slow.clear();  // not begun: never will be
  }
  const auto end = std::chrono::steady_clock::now() + bound;
  while (m.busy.load() > 0 && std::chrono::steady_clock::now() < end) std::this_thread::sleep_for(std::chrono::milliseconds{10});
  return m.busy.load() == 0;
}

HttpServer::~HttpServer() = default;

bool HttpServer::tls() const { return impl_->tls != nullptr; }

Result<int, std::string> HttpServer::bind(const std::string& host, int port) {
  auto& m = *impl_;
  if (m.opt.tls_cert_file.empty() != m.opt.tls_key_file.empty()) {
    return std::string{"TLS needs both tls_cert_file and tls_key_file"};
  }
  if (!m.opt.tls_cert_file.empty()) {
    m.tls = SSL_CTX_new(TLS_server_method());
    SSL_CTX_set_min_proto_version(m.tls, TLS1_2_VERSION);
    // A client's renegotiation costs the server a handshake each time it asks (TLS 1.2;
    // TLS 1.3 has none).
    SSL_CTX_set_options(m.tls, SSL_OP_NO_RENEGOTIATION);
    const auto ssl_error = [] {
      char text[256] = "";
      ERR_error_string_n(ERR_get_error(), text, sizeof text);
      ERR_clear_error();
      return std::string{text};
    };
    if (SSL_CTX_use_certificate_chain_file(m.tls, m.opt.tls_cert_file.c_str()) != 1) {
      return fmt::format("cannot load the TLS certificate {}: {}", m.opt.tls_cert_file, ssl_error());
    }
    if (SSL_CTX_use_PrivateKey_file(m.tls, m.opt.tls_key_file.c_str(), SSL_FILETYPE_PEM) != 1) {
      return fmt::format("cannot load the TLS key {}: {}", m.opt.tls_key_file, ssl_error());
    }
    if (SSL_CTX_check_private_key(m.tls) != 1) {
      return fmt::format("the TLS key {} does not match the certificate {}", m.opt.tls_key_file, m.opt.tls_cert_file);
    }
  }
  auto listening = protocol::listen_tcp(host, static_cast<std::uint16_t>(port), 512);
  if (!listening) return listening.error();
  m.listen_fd = listening->fd.release();
  const int bound = listening->port;
  m.epoll_fd = ::epoll_create1(EPOLL_CLOEXEC);
  m.wake_fd = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  for (int fd : {m.listen_fd, m.wake_fd}) {
    epoll_event ev{};
    ev.events = EPOLLIN;
    ev.data.fd = fd;
    ::epoll_ctl(m.epoll_fd, EPOLL_CTL_ADD, fd, &ev);
  }
  for (int i = 0; i < std::max(1, m.opt.workers); ++i) m.workers.emplace_back([&m] { m.worker(false); });
  if (m.hooks.slow) {
    for (int i = 0; i < std::max(1, m.opt.slow_workers); ++i) m.workers.emplace_back([&m] { m.worker(true); });
  }
  return bound;
}

void HttpServer::serve() {
  if (impl_->listen_fd < 0) return;
  impl_->loop();
}

void HttpServer::stop() {
  impl_->stopping.store(true);
  if (impl_->wake_fd >= 0) impl_->wake();
}

}  // namespace nxtloop::daemon
