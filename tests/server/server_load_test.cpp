// Bounded loopback load test: 20 concurrent sessions, each with its own query, asking for
// suggestion pages back to back for INSPIRE_LOAD_SECONDS (default 6 s in `make test`; `make
// loadtest` runs 60 s, optionally on INSPIRE_LOAD_LIBRARY). Every request must succeed (200,
// an event stream that ends with "done", no "error" event). Prints p50 / p99 latency; no time
// is asserted.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <mutex>
#include <thread>

#include "server_fixture.h"

using namespace inspire;
using namespace inspire::test;
using json = nlohmann::json;

TEST(ServerLoad, TwentySessionsZeroErrors) {
  const char* secs_env = std::getenv("INSPIRE_LOAD_SECONDS");
  const double seconds = secs_env ? std::atof(secs_env) : 6.0;
  const int sessions = 20;
  ServerOptions o;
  if (const char* lib = std::getenv("INSPIRE_LOAD_LIBRARY")) o.libraries = {lib};
  TestServer t(o);
  const int port = t.server->port();

  struct Query {
    const char* cls;
    int index;
    const char* drop;
  };
  const Query queries[] = {{"Airplane", 1, "wing"}, {"Chair", 1, "leg"}, {"Table", 1, "leg"}, {"Airplane", 3, "tail"}};
  std::vector<double> latencies;
  std::mutex mu;
  std::atomic<int> errors{0}, requests{0};
  std::vector<std::string> messages;
  const auto t0 = std::chrono::steady_clock::now();
  const auto deadline = t0 + std::chrono::milliseconds(static_cast<long long>(seconds * 1000));
  std::vector<std::thread> threads;
  for (int k = 0; k < sessions; ++k)
    threads.emplace_back([&, k] {
      httplib::Client c("127.0.0.1", port);
      c.set_read_timeout(300, 0);
      c.set_bearer_token_auth(t.token.c_str());
      auto fail = [&](const std::string& m) {
        errors++;
        std::lock_guard lock(mu);
        messages.push_back(m);
      };
      auto r = c.Post("/api/sessions");
      if (!r || r->status != 201) return fail("session");
      const std::string sid = json::parse(r->body)["session"];
      const Query& q = queries[k % 4];
      r = c.Post(("/api/sessions/" + sid + "/query?name=q.obj").c_str(), obj_without(q.cls, q.index + k / 4, q.drop),
                 "application/octet-stream");
      if (!r || r->status != 200) return fail("upload " + (r ? r->body : std::string("no response")));
      do {
        const auto a = std::chrono::steady_clock::now();
        r = c.Get(("/api/sessions/" + sid + "/suggestions").c_str());
        const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a).count();
        requests++;
        if (!r || r->status != 200) {
          fail("stream status " + (r ? std::to_string(r->status) : std::string("none")));
          continue;
        }
        const auto ev = parse_sse(r->body);
        bool done = !ev.empty() && ev.back().first == "done", err = false;
        for (const auto& e : ev) err = err || e.first == "error";
        if (!done || err) {
          fail("stream without done: " + r->body.substr(0, 300));
          continue;
        }
        std::lock_guard lock(mu);
        latencies.push_back(ms);
      } while (std::chrono::steady_clock::now() < deadline);
    });
  for (auto& th : threads) th.join();
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::sort(latencies.begin(), latencies.end());
  auto pct = [&](double p) {
    if (latencies.empty()) return 0.0;
    return latencies[std::min(latencies.size() - 1, static_cast<std::size_t>(p * static_cast<double>(latencies.size() - 1) + 0.5))];
  };
  double load1 = 0;
  std::ifstream("/proc/loadavg") >> load1;
  std::printf("load test: %d sessions, %.0f s requested (%.1f s wall), %d requests, %d errors; latency of a full "
              "suggestion page: p50 %.0f ms, p99 %.0f ms, min %.0f ms, max %.0f ms (resolution 1 ms, steady_clock); "
              "%.2f pages/s; hardware threads %u, load average %.2f\n",
              sessions, seconds, wall, requests.load(), errors.load(), pct(0.5), pct(0.99),
              latencies.empty() ? 0 : latencies.front(), latencies.empty() ? 0 : latencies.back(),
              static_cast<double>(latencies.size()) / wall, std::thread::hardware_concurrency(), load1);
  for (std::size_t i = 0; i < std::min<std::size_t>(messages.size(), 5); ++i) std::printf("  error: %s\n", messages[i].c_str());
  EXPECT_EQ(errors.load(), 0);
  EXPECT_GE(static_cast<int>(latencies.size()), sessions);
}
