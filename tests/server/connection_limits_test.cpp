// Bounded connections (server/bounded_http.h, issue 27): half-open connections do not silence
// the server, a connection beyond the cap is refused at once, a request head that trickles is
// cut at its deadline, an oversized Content-Length is answered 413 before any of the body is
// sent, chunked bodies are refused and unsized ones are empty. Loopback only; every wait is bounded.
//
// The project's rule is not to assert times; the issue's liveness requirement ("/api/health
// keeps answering within a second") is asserted against a generous deadline (2.5 s), and
// every other wait only bounds how long a failing test takes.
#include <gtest/gtest.h>
#include <poll.h>

#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

#include "server_fixture.h"

using namespace inspire;
using namespace inspire::test;
using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

namespace {

double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// Connections that sent half a request head and then nothing; closed by the destructor.
struct HalfOpen {
  std::vector<int> fds;
  HalfOpen(const TestServer& t, int n) {
    const std::string half = "GET /api/health HTTP/1.1\r\nHost: " + t.host() + "\r\nAuthorization: Bea";
    for (int k = 0; k < n; ++k) {
      const int fd = connect_loopback(t.server->port(), 10);
      if (fd < 0) continue;
      ::send(fd, half.data(), half.size(), MSG_NOSIGNAL);
      fds.push_back(fd);
    }
  }
  ~HalfOpen() { release(); }
  void release() {
    for (int fd : fds) ::close(fd);
    fds.clear();
  }
};

// True when the server closed `fd` (or answered and closed) within `timeout_s`.
bool closed_within(int fd, double timeout_s) {
  const auto t0 = Clock::now();
  char buf[4096];
  while (since(t0) < timeout_s) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 100) <= 0) continue;
    if (::recv(fd, buf, sizeof buf, MSG_DONTWAIT) <= 0) return true;
  }
  return false;
}

}  // namespace

TEST(ConnectionLimits, FiftyHalfOpenConnectionsDoNotSilenceHealth) {
  TestServer t;
  HalfOpen held(t, 50);
  ASSERT_EQ(held.fds.size(), 50u);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // every one accepted and waiting for its head
  for (int k = 0; k < 5; ++k) {
    auto c = std::make_unique<httplib::Client>("127.0.0.1", t.server->port());
    c->set_bearer_token_auth(t.token.c_str());
    c->set_connection_timeout(3, 0);
    c->set_read_timeout(3, 0);
    const auto t0 = Clock::now();
    auto r = c->Get("/api/health");
    const double s = since(t0);
    ASSERT_TRUE(r) << "health went silent with 50 half-open connections (request " << k << ")";
    EXPECT_EQ(r->status, 200);
    EXPECT_LT(s, 2.5) << "health took " << s << " s";
  }
  // The server still serves everything else while they are held, and after.
  const std::string sid = t.new_session();
  EXPECT_EQ(t.client->Get(("/api/sessions/" + sid).c_str())->status, 200);
  held.release();
  EXPECT_EQ(t.client->Get("/api/health")->status, 200);
}

TEST(ConnectionLimits, HalfOpenHeadIsCutAtItsDeadline) {
  ServerOptions o;
  o.head_timeout_s = 1;
  TestServer t(o);
  HalfOpen held(t, 3);
  ASSERT_EQ(held.fds.size(), 3u);
  for (int fd : held.fds) EXPECT_TRUE(closed_within(fd, 10)) << "a half-open connection was kept past its head deadline";
  // A head that trickles in, a byte every 200 ms, is cut too (the deadline is for the whole head).
  const int fd = connect_loopback(t.server->port(), 10);
  ASSERT_GE(fd, 0);
  const std::string head = "GET /api/health HTTP/1.1\r\nHost: " + t.host() + "\r\nX-Slow: " + std::string(100, 'a');
  bool cut = false;
  for (std::size_t i = 0; i < head.size() && !cut; ++i) {
    if (::send(fd, &head[i], 1, MSG_NOSIGNAL) != 1) cut = true;
    cut = cut || closed_within(fd, 0.2);
  }
  EXPECT_TRUE(cut) << "a trickling head was read for " << head.size() * 0.2 << " s";
  ::close(fd);
  EXPECT_EQ(t.client->Get("/api/health")->status, 200);
}

TEST(ConnectionLimits, ConnectionsBeyondTheCapAre503AtOnce) {
  ServerOptions o;
  o.max_connections = 8;
  TestServer t(o);
  HalfOpen held(t, 8);
  ASSERT_EQ(held.fds.size(), 8u);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const int fd = connect_loopback(t.server->port(), 5);
  ASSERT_GE(fd, 0);
  const auto t0 = Clock::now();
  const std::string resp = read_all(fd);  // sends nothing: the answer comes on its own
  ::close(fd);
  EXPECT_EQ(status_of(resp), 503) << resp;
  EXPECT_LT(since(t0), 4.0);
  held.release();
  for (int k = 0; k < 100; ++k) {  // the held workers see their clients go, then serve again
    auto r = t.client->Get("/api/health");
    if (r && r->status == 200) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  auto r = t.client->Get("/api/health");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
}

TEST(ConnectionLimits, OversizedContentLengthIs413BeforeTheBody) {
  TestServer t;  // 1 MB upload limit
  const std::string s = "/api/sessions/" + t.new_session();
  for (const std::string& expect : std::vector<std::string>{"", "Expect: 100-continue\r\n"}) {
    const int fd = connect_loopback(t.server->port(), 5);
    ASSERT_GE(fd, 0);
    const std::string head = "POST " + s + "/query?name=big.obj HTTP/1.1\r\nHost: " + t.host() + "\r\nAuthorization: Bearer " +
                             t.token + "\r\nContent-Type: application/octet-stream\r\nContent-Length: 1000000000\r\n" + expect + "\r\n";
    ::send(fd, head.data(), head.size(), MSG_NOSIGNAL);
    const auto t0 = Clock::now();
    const std::string resp = read_all(fd);  // no body sent: the 413 must come anyway, and the connection close
    const double waited = since(t0);
    ::close(fd);
    EXPECT_EQ(status_of(resp), 413) << expect << resp;
    EXPECT_EQ(resp.find("100 Continue"), std::string::npos) << resp;
    EXPECT_NE(body_of(resp).find("too large"), std::string::npos) << resp;
    EXPECT_LT(waited, 4.0) << "the 413 waited for a body";
  }
  // Also for a stranger (no token): the size is checked first.
  EXPECT_EQ(status_of(raw_request(t.server->port(), "POST /api/sessions HTTP/1.1\r\nHost: " + t.host() +
                                                        "\r\nContent-Length: 99999999999\r\n\r\n", 5)),
            413);
  EXPECT_EQ(t.client->Get("/api/health")->status, 200);
}

TEST(ConnectionLimits, ChunkedBodiesAre411AndUnsizedOnesEmpty) {
  TestServer t;
  const std::string s = "/api/sessions/" + t.new_session();
  const std::string head = "POST " + s + "/query?name=a.obj HTTP/1.1\r\nHost: " + t.host() + "\r\nAuthorization: Bearer " + t.token + "\r\n";
  std::string resp = raw_request(t.server->port(), head + "Transfer-Encoding: chunked\r\n\r\n7\r\nv 0 0 0\r\n0\r\n\r\n", 5);
  EXPECT_EQ(status_of(resp), 411) << resp;
  // Neither Content-Length nor chunked: no body (HTTP/1.1), answered at once, not read until the client closes.
  const int fd = connect_loopback(t.server->port(), 5);
  ASSERT_GE(fd, 0);
  const std::string post = "POST /api/sessions HTTP/1.1\r\nHost: " + t.host() + "\r\nAuthorization: Bearer " + t.token + "\r\n\r\n";
  ::send(fd, post.data(), post.size(), MSG_NOSIGNAL);
  char buf[4096];
  const ssize_t n = ::recv(fd, buf, sizeof buf, 0);  // the connection stays open: read one answer only
  ::close(fd);
  EXPECT_EQ(n > 0 ? status_of(std::string(buf, static_cast<std::size_t>(n))) : -1, 201);
  resp = raw_request(t.server->port(), head + "Content-Length: 12abc\r\n\r\n", 5);
  EXPECT_EQ(status_of(resp), 400) << resp;
  EXPECT_TRUE(json::parse(t.client->Get(s.c_str())->body)["query"].is_null());
}

// A kept-alive connection serves request after request; an event stream holds its connection
// and the rest of the server goes on.
TEST(ConnectionLimits, KeepAliveAndEventStreamsStillWork) {
  TestServer t;
  httplib::Client c("127.0.0.1", t.server->port());
  c.set_keep_alive(true);
  c.set_bearer_token_auth(t.token.c_str());
  for (int k = 0; k < 20; ++k) {
    auto r = c.Get("/api/health");
    ASSERT_TRUE(r) << k;
    EXPECT_EQ(r->status, 200);
  }
  const std::string sid = t.new_session();
  auto r = t.client->Post(("/api/sessions/" + sid + "/query?name=q.obj").c_str(), obj_without("Chair", 1, "leg"), "application/octet-stream");
  ASSERT_TRUE(r && r->status == 200) << (r ? r->body : "no response");
  std::vector<std::thread> streams;
  std::atomic<int> done{0};
  for (int k = 0; k < 3; ++k)
    streams.emplace_back([&] {
      httplib::Client sc("127.0.0.1", t.server->port());
      sc.set_bearer_token_auth(t.token.c_str());
      sc.set_read_timeout(120, 0);
      auto sr = sc.Get(("/api/sessions/" + sid + "/suggestions").c_str());
      if (sr && sr->status == 200 && !parse_sse(sr->body).empty() && parse_sse(sr->body).back().first == "done") ++done;
    });
  EXPECT_EQ(t.client->Get("/api/health")->status, 200);
  for (auto& th : streams) th.join();
  EXPECT_EQ(done.load(), 3);
}
