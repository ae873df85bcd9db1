// An httplib::Server whose connections cannot starve it (issue 27, "Bounded connections").
//
// cpp-httplib 0.11.4 as Debian ships it (a compiled library, libcpp-httplib.so: its
// CPPHTTPLIB_* macros are fixed at Debian's build) serves every connection on one thread of a
// fixed pool, and:
//   - set_read_timeout is a per-recv() silence limit, not a limit for the request: a client
//     sending half a header (or a byte every few seconds) holds its worker for that long, or
//     for ever; 48 such connections silenced the whole server;
//   - between keep-alive requests it waits keep_alive_timeout (5 s) polling in 10 ms steps;
//   - for a Content-Length above set_payload_max_length it first reads and discards the whole
//     body (skip_content_with_length), so a client that sends the header and waits holds the
//     worker until the read timeout (30 s here) before the 413 goes out, and the connection is
//     kept alive afterwards (the unread body would be parsed as the next request);
//   - chunked bodies are not limited at all, and a POST without Content-Length is read until
//     the client closes;
//   - the listen backlog is CPPHTTPLIB_LISTEN_BACKLOG = 5, compiled in.
//
// This class takes over the per-connection loop (it overrides the virtual
// process_and_close_socket and calls the protected process_request with a stream of its own)
// and the task queue:
//   - a worker pool that grows, one thread per open connection, up to `max_connections`;
//     a connection beyond that is answered 503 and closed at once on the accepting thread;
//   - the request line and headers must arrive within `head_timeout_s` in all (and be at most
//     `max_head_bytes`); a body must keep coming (`idle_timeout_s` of silence at most) and
//     arrive within idle + length / `min_body_rate`; an idle kept-alive connection is closed
//     after `idle_timeout_s`;
//   - a Content-Length above `max_body_bytes` is answered 413 as soon as the headers are in,
//     before any of the body is read (an Expect: 100-continue client never sends it); a chunked
//     body is answered 411; the connection is then closed (after a short bounded drain so a
//     client that sends its body anyway still reads the answer); a request with neither
//     Content-Length nor chunking has no body (as HTTP says), not one read until the client
//     closes;
//   - the listen backlog is raised to `max_connections` (listen() again after bind);
//   - shutdown() wakes every connection waiting for bytes, so stopping takes no timeout.
//
// A refused request gets only a status here; the error handler (set_error_handler) writes its
// body. Use set_request_guard, not set_pre_routing_handler (this class owns that hook).
// Thread-safety: configure (setters, set_request_guard) before serving; bind and listen from
// one controlling thread; shutdown() and open_connections() from any thread.
//
// Include after Eigen: <httplib.h> pulls in <resolv.h>, whose `_res` macro breaks Eigen.
#pragma once

#include <atomic>
#include <cstddef>
#include <string>

#include <httplib.h>

namespace inspire {

struct HttpLimits {
  int max_connections = 128;         // served at once (one worker thread each, made as needed)
  double head_timeout_s = 5;         // request line + headers, in all, from the first wait
  double idle_timeout_s = 5;         // silence while a body comes; idle keep-alive connection
  double min_body_rate = 1 << 20;    // bytes/s a body of n bytes gets: idle + n / rate seconds
  double write_timeout_s = 10;       // a client that stops reading (SO_SNDTIMEO)
  std::size_t max_head_bytes = 64u << 10;
  std::size_t max_body_bytes = 64u << 20;  // larger Content-Length: 413 before the body
  int keep_alive_requests = 100;     // requests per connection
};

class BoundedHttpServer : public httplib::Server {
 public:
  explicit BoundedHttpServer(HttpLimits limits = {});
  ~BoundedHttpServer() override;
  BoundedHttpServer(const BoundedHttpServer&) = delete;
  BoundedHttpServer& operator=(const BoundedHttpServer&) = delete;

  // Runs for every request after its headers (and after the body checks above), before
  // routing and before the body is read. Returning Handled answers with `res` as set
  // (status only: the error handler writes the body; or a redirect); a request with a body
  // that is refused this way closes its connection after the answer.
  void set_request_guard(HandlerWithResponse guard);

  // Binds `host` (port 0 = any free port) and sets the backlog; the bound port, or -1.
  int bind(const std::string& host, int port);
  // Wakes every connection waiting to read, then httplib::Server::stop(). Idempotent.
  void shutdown();
  int open_connections() const { return open_.load(); }
  const HttpLimits& limits() const { return limits_; }

 private:
  bool process_and_close_socket(socket_t sock) override;

  const HttpLimits limits_;
  HandlerWithResponse guard_;
  int wake_fd_ = -1;  // eventfd: readable once shutdown() ran
  std::atomic<int> open_{0};
};

}  // namespace inspire
