#include "server/bounded_http.h"

#include "core/printable.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace inspire {

namespace {

using Clock = std::chrono::steady_clock;

Clock::duration seconds(double s) { return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s)); }

// Set on the accepting thread while it refuses a connection beyond the cap (GrowingPool).
thread_local bool t_over_capacity = false;

// A TaskQueue of one task per connection: a thread per running task, made when no idle one is
// there, kept for reuse, at most `max`. A task beyond that runs at once on the caller's (the
// accept loop's) thread with t_over_capacity set, which makes it refuse its connection.
class GrowingPool : public httplib::TaskQueue {
 public:
  explicit GrowingPool(int max) : max_(static_cast<std::size_t>(std::max(1, max))) {}
  ~GrowingPool() override { shutdown(); }

  void enqueue(std::function<void()> fn) override {
    std::unique_lock lock(mu_);
    if (stop_ || busy_ + jobs_.size() >= max_) {
      lock.unlock();
      t_over_capacity = true;
      fn();
      t_over_capacity = false;
      return;
    }
    jobs_.push_back(std::move(fn));
    if (idle_ < jobs_.size() && threads_.size() < max_) threads_.emplace_back([this] { work(); });
    cv_.notify_one();
  }

  void shutdown() override {
    {
      std::lock_guard lock(mu_);
      stop_ = true;
    }
    cv_.notify_all();
    for (auto& t : threads_)
      if (t.joinable()) t.join();
  }

 private:
  void work() {
    std::unique_lock lock(mu_);
    for (;;) {
      ++idle_;
      cv_.wait(lock, [&] { return stop_ || !jobs_.empty(); });
      --idle_;
      if (jobs_.empty()) return;  // stopping
      std::function<void()> fn = std::move(jobs_.front());
      jobs_.pop_front();
      ++busy_;
      lock.unlock();
      fn();
      lock.lock();
      --busy_;
    }
  }

  const std::size_t max_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<std::function<void()>> jobs_;
  std::vector<std::thread> threads_;
  std::size_t idle_ = 0, busy_ = 0;
  bool stop_ = false;
};

// The connection's byte stream for httplib: buffered reads that fail once the current phase's
// deadline passes (head: head_timeout in all; body: idle + length / rate), once the head grows
// past max_head_bytes, after idle_timeout of silence, or when the server wakes it to stop.
class ConnectionStream final : public httplib::Stream {
 public:
  ConnectionStream(int fd, int wake_fd, const HttpLimits& l) : fd_(fd), wake_fd_(wake_fd), l_(l), buf_(16384) {}

  void begin_head() {
    deadline_ = Clock::now() + seconds(l_.head_timeout_s);
    budget_ = l_.max_head_bytes;
  }
  void begin_body(std::size_t length) {
    deadline_ = Clock::now() + seconds(l_.idle_timeout_s + static_cast<double>(length) / l_.min_body_rate);
    budget_ = SIZE_MAX;
  }
  // True when a request's first bytes are buffered or arrive within `timeout_s`.
  bool wait_for_request(double timeout_s) {
    return off_ < len_ || wait_readable(Clock::now() + seconds(timeout_s));
  }
  bool failed() const { return failed_; }

  bool is_readable() const override {
    return off_ < len_ || wait_readable(std::min(deadline_, Clock::now() + seconds(l_.idle_timeout_s)));
  }
  bool is_writable() const override {
    pollfd p{fd_, POLLOUT, 0};
    if (::poll(&p, 1, static_cast<int>(l_.write_timeout_s * 1000)) <= 0 || (p.revents & (POLLERR | POLLHUP))) return false;
    char c;
    const ssize_t n = ::recv(fd_, &c, 1, MSG_PEEK | MSG_DONTWAIT);
    return n > 0 || (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK));  // 0: the client closed
  }
  ssize_t read(char* ptr, std::size_t size) override {
    if (budget_ == 0) return fail();
    if (off_ == len_) {
      if (!is_readable()) return fail();
      const ssize_t n = ::recv(fd_, buf_.data(), buf_.size(), 0);
      if (n <= 0) return n;
      off_ = 0;
      len_ = static_cast<std::size_t>(n);
    }
    const std::size_t n = std::min({size, len_ - off_, budget_});
    std::memcpy(ptr, buf_.data() + off_, n);
    off_ += n;
    if (budget_ != SIZE_MAX) budget_ -= n;
    return static_cast<ssize_t>(n);
  }
  ssize_t write(const char* ptr, std::size_t size) override {
    if (!is_writable()) return -1;
    return ::send(fd_, ptr, size, MSG_NOSIGNAL);
  }
  void get_remote_ip_and_port(std::string& ip, int& port) const override { address(::getpeername, ip, port); }
  void get_local_ip_and_port(std::string& ip, int& port) const override { address(::getsockname, ip, port); }
  socket_t socket() const override { return fd_; }

 private:
  ssize_t fail() {
    failed_ = true;
    return -1;
  }
  bool wait_readable(Clock::time_point until) const {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(until - Clock::now()).count();
    if (left <= 0) return false;
    pollfd p[2] = {{fd_, POLLIN, 0}, {wake_fd_, POLLIN, 0}};
    const int r = ::poll(p, 2, static_cast<int>(std::min<long long>(left, 1 << 30)));
    return r > 0 && !(p[1].revents & POLLIN) && (p[0].revents & (POLLIN | POLLHUP | POLLERR));
  }
  void address(int (*get)(int, sockaddr*, socklen_t*), std::string& ip, int& port) const {
    sockaddr_storage a{};
    socklen_t n = sizeof a;
    ip.clear();
    port = -1;
    if (get(fd_, reinterpret_cast<sockaddr*>(&a), &n) != 0) return;
    char text[INET6_ADDRSTRLEN] = {};
    if (a.ss_family == AF_INET) {
      const auto* v4 = reinterpret_cast<const sockaddr_in*>(&a);
      ::inet_ntop(AF_INET, &v4->sin_addr, text, sizeof text);
      port = ntohs(v4->sin_port);
    } else if (a.ss_family == AF_INET6) {
      const auto* v6 = reinterpret_cast<const sockaddr_in6*>(&a);
      ::inet_ntop(AF_INET6, &v6->sin6_addr, text, sizeof text);
      port = ntohs(v6->sin6_port);
    }
    ip = text;
  }

  const int fd_, wake_fd_;
  const HttpLimits& l_;
  std::vector<char> buf_;
  std::size_t off_ = 0, len_ = 0;
  std::size_t budget_ = 0;
  Clock::time_point deadline_ = Clock::now();
  bool failed_ = false;
};

bool is_chunked(const httplib::Request& req) {
  const std::string te = ascii_lower(req.get_header_value("Transfer-Encoding"));
  return te.find("chunked") != std::string::npos;
}

// Per connection, on its worker thread (t_connection points at it while it is served).
struct Connection {
  ConnectionStream* stream = nullptr;
  int refuse = 0;            // status to answer the current request with, before reading its body
  bool has_body = false;     // the current request announced a body
  bool close_after = false;  // close once the current answer is written (a body stays unread)
};
thread_local Connection* t_connection = nullptr;

// Called by the request parser once the request line and headers are in (setup_request):
// refuses bodies it will not read, and gives the body its deadline.
void on_headers(httplib::Request& req, Connection& c, const HttpLimits& l) {
  c.refuse = 0;
  std::size_t length = 0;
  const bool reads_body = req.method == "POST" || req.method == "PUT" || req.method == "PATCH" || req.method == "DELETE";
  if (is_chunked(req)) {
    c.refuse = 411;
  } else if (req.has_header("Content-Length")) {
    const std::string v = req.get_header_value("Content-Length");
    const bool digits = !v.empty() && v.size() <= 19 && std::all_of(v.begin(), v.end(), [](char ch) { return ch >= '0' && ch <= '9'; });
    const unsigned long long n = digits ? std::stoull(v) : 0;
    if (!digits) c.refuse = 400;
    else if (n > l.max_body_bytes) c.refuse = 413;
    length = static_cast<std::size_t>(n);
  } else if (req.method == "POST" || req.method == "PUT" || req.method == "PATCH") {
    req.set_header("Content-Length", "0");  // no length, not chunked: no body (RFC 9112 6.3); httplib would read to EOF
  }
  c.has_body = length > 0 || c.refuse != 0;
  c.close_after = c.refuse != 0 || (length > 0 && !reads_body);  // httplib leaves a GET's body unread
  c.stream->begin_body(c.refuse ? 0 : length);
}

// drain: the client may still be sending a body we did not read; closing now would reset the
// connection and could lose our answer, so send FIN first and read what comes for a moment.
void close_connection(int sock, bool drain) {
  if (drain) {
    ::shutdown(sock, SHUT_WR);
    const auto until = Clock::now() + std::chrono::seconds(2);
    char buf[16384];
    for (;;) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(until - Clock::now()).count();
      pollfd p{sock, POLLIN, 0};
      if (left <= 0 || ::poll(&p, 1, static_cast<int>(std::min<long long>(left, 200))) <= 0) break;
      if (::recv(sock, buf, sizeof buf, MSG_DONTWAIT) <= 0) break;
    }
  }
  ::shutdown(sock, SHUT_RDWR);
  ::close(sock);
}

}  // namespace

BoundedHttpServer::BoundedHttpServer(HttpLimits limits) : limits_(limits) {
  wake_fd_ = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  const int cap = limits_.max_connections;
  new_task_queue = [cap] { return new GrowingPool(cap); };
  const auto usec = [](double s) { return static_cast<time_t>((s - static_cast<double>(static_cast<time_t>(s))) * 1e6); };
  set_read_timeout(static_cast<time_t>(limits_.idle_timeout_s), usec(limits_.idle_timeout_s));
  set_write_timeout(static_cast<time_t>(limits_.write_timeout_s), usec(limits_.write_timeout_s));
  set_keep_alive_timeout(static_cast<time_t>(std::max(1.0, limits_.idle_timeout_s)));
  set_keep_alive_max_count(static_cast<std::size_t>(std::max(1, limits_.keep_alive_requests)));
  set_payload_max_length(limits_.max_body_bytes);
  set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
    Connection* c = t_connection;
    if (c && c->refuse) {
      res.status = c->refuse;
      c->close_after = true;
      return HandlerResponse::Handled;
    }
    if (guard_ && guard_(req, res) == HandlerResponse::Handled) {
      if (c && c->has_body) c->close_after = true;
      return HandlerResponse::Handled;
    }
    return HandlerResponse::Unhandled;
  });
  // Expect: 100-continue with a body we refuse: the answer instead of "100 Continue".
  set_expect_100_continue_handler([](const httplib::Request&, httplib::Response& res) {
    Connection* c = t_connection;
    if (!c || !c->refuse) return 100;
    res.status = c->refuse;
    return res.status;
  });
}

BoundedHttpServer::~BoundedHttpServer() {
  if (wake_fd_ >= 0) ::close(wake_fd_);
}

void BoundedHttpServer::set_request_guard(HandlerWithResponse guard) { guard_ = std::move(guard); }

int BoundedHttpServer::bind(const std::string& host, int port) {
  std::uint64_t drained;
  while (::read(wake_fd_, &drained, sizeof drained) > 0) {
  }
  const int bound = port == 0 ? bind_to_any_port(host) : (bind_to_port(host, port) ? port : -1);
  if (bound > 0) ::listen(svr_sock_, std::max(16, limits_.max_connections));  // Linux: listen() again sets the backlog
  return bound;
}

void BoundedHttpServer::shutdown() {
  const std::uint64_t one = 1;
  if (::write(wake_fd_, &one, sizeof one) < 0) {
    // the counter is already non-zero: every waiter is awake
  }
  stop();
}

bool BoundedHttpServer::process_and_close_socket(socket_t sock) {
  if (t_over_capacity) {
    static const std::string body = R"({"error":"the server has too many open connections; try again","status":503})";
    static const std::string busy = "HTTP/1.1 503 Service Unavailable\r\nContent-Type: application/json\r\nConnection: close\r\n"
                                    "Content-Length: " + std::to_string(body.size()) + "\r\n\r\n" + body;
    ::send(sock, busy.data(), busy.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    close_connection(sock, false);
    return false;
  }
  ++open_;
  Connection c;
  ConnectionStream stream(sock, wake_fd_, limits_);
  c.stream = &stream;
  t_connection = &c;
  bool ok = false;
  stream.begin_head();
  for (int n = 0; n < limits_.keep_alive_requests && svr_sock_ != INVALID_SOCKET; ++n) {
    if (!stream.wait_for_request(n == 0 ? limits_.head_timeout_s : limits_.idle_timeout_s)) break;
    if (n > 0) stream.begin_head();  // the first request's head counts from the accept
    c.close_after = false;
    bool closed = false;
    ok = process_request(stream, n + 1 == limits_.keep_alive_requests, closed,
                         [this, &c](httplib::Request& req) { on_headers(req, c, limits_); });
    if (!ok || closed || c.close_after || stream.failed()) break;
  }
  t_connection = nullptr;
  close_connection(sock, c.close_after);
  --open_;
  return ok;
}

}  // namespace inspire
