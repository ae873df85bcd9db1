// Only the user's own browser and scripts (server/access_guard.h, issue 27): the token and its
// checks on their own, then in a server on an ephemeral loopback port: missing or wrong token
// -> 401 on every /api route, Bearer, the ?token= -> cookie exchange, wrong Host and foreign
// Origin -> 403, a cross-site text/plain POST, 300 session creations without the token, the
// session cap of the token, no CORS headers.
#include <gtest/gtest.h>

#include <map>
#include <set>

#include "core/error.h"
#include "server/access_guard.h"
#include "server_fixture.h"

using namespace inspire;
using namespace inspire::test;
using json = nlohmann::json;

namespace {

std::string request(const TestServer& t, const std::string& method, const std::string& target, const std::string& headers,
                    const std::string& body = "") {
  return raw_request(t.server->port(), method + " " + target + " HTTP/1.1\r\n" + headers + "Content-Length: " +
                                           std::to_string(body.size()) + "\r\nConnection: close\r\n\r\n" + body);
}

void expect_refused(const std::string& resp, int status, const std::string& what) {
  EXPECT_EQ(status_of(resp), status) << what << ": " << resp.substr(0, 300);
  const json j = json::parse(body_of(resp), nullptr, false);
  EXPECT_TRUE(j.is_object() && j.contains("error") && j["error"].is_string()) << what << ": " << resp.substr(0, 300);
}

int sessions(TestServer& t) { return t.json_of(t.client->Get("/api/health"))["sessions"].get<int>(); }

}  // namespace

TEST(AccessGuard, RandomTokensAre32HexDigitsAndDiffer) {
  std::set<std::string> seen;
  for (int k = 0; k < 50; ++k) {
    const std::string tok = AccessGuard::random_token();
    EXPECT_EQ(tok.size(), 32u);
    EXPECT_EQ(tok.find_first_not_of("0123456789abcdef"), std::string::npos) << tok;
    seen.insert(tok);
  }
  EXPECT_EQ(seen.size(), 50u);
  EXPECT_EQ(AccessGuard("").token().size(), 32u);
}

TEST(AccessGuard, RefusesEmptyShortAndOddTokens) {
  for (const std::string& bad : std::vector<std::string>{"short", "fifteen-chars-x", "has space in it 123", "semi;colon-0123456789", "quote\"0123456789abc",
                                std::string(300, 'a')})
    EXPECT_THROW(AccessGuard::check_token(bad), InputError) << bad;
  EXPECT_THROW(AccessGuard::check_token(""), InputError);
  EXPECT_NO_THROW(AccessGuard::check_token("sixteen-chars-ok"));
  EXPECT_EQ(AccessGuard("my.own_token~0123-456").token(), "my.own_token~0123-456");
  ServerOptions o;
  o.libraries = {server_test_library()};
  o.token = "too-short";
  EXPECT_THROW(Server{o}, InputError);
}

TEST(AccessGuard, ConstantTimeEqual) {
  EXPECT_TRUE(constant_time_equal("abcdef", "abcdef"));
  EXPECT_FALSE(constant_time_equal("abcdef", "abcdeg"));
  EXPECT_FALSE(constant_time_equal("abcdef", "abcde"));
  EXPECT_FALSE(constant_time_equal("", "a"));
  EXPECT_TRUE(constant_time_equal("", ""));
}

TEST(AccessGuard, HostsAndOriginsOfTheAddressServed) {
  AccessGuard g("0123456789abcdef0123");
  g.listen_on("127.0.0.1", 8123);
  for (const char* ok : {"127.0.0.1:8123", "localhost:8123", "LocalHost:8123", "[::1]:8123"}) EXPECT_TRUE(g.host_allowed(ok)) << ok;
  for (const char* bad : {"", "evil.example", "evil.example:8123", "127.0.0.1", "127.0.0.1:8124", "localhost", "127.0.0.1:8123.evil",
                          "127.0.0.2:8123", "localhost.evil.example:8123", "0.0.0.0:8123"})
    EXPECT_FALSE(g.host_allowed(bad)) << bad;
  EXPECT_TRUE(g.origin_allowed("http://127.0.0.1:8123"));
  EXPECT_TRUE(g.origin_allowed("http://localhost:8123"));
  for (const char* bad : {"null", "http://evil.example", "https://127.0.0.1:8123", "http://127.0.0.1:8124", "http://127.0.0.1",
                          "file://", ""})
    EXPECT_FALSE(g.origin_allowed(bad)) << bad;
  EXPECT_EQ(g.cookie_name(), "inspire_token_8123");
  EXPECT_EQ(g.open_url(), "http://127.0.0.1:8123/?token=0123456789abcdef0123");
  AccessGuard p80("0123456789abcdef0123");
  p80.listen_on("127.0.0.1", 80);
  EXPECT_TRUE(p80.host_allowed("localhost"));  // browsers leave the default port out
  AccessGuard lan("0123456789abcdef0123");
  lan.listen_on("192.168.1.20", 9000);
  EXPECT_TRUE(lan.host_allowed("192.168.1.20:9000"));
  EXPECT_TRUE(lan.host_allowed("127.0.0.1:9000"));
  EXPECT_EQ(lan.open_url(), "http://192.168.1.20:9000/?token=0123456789abcdef0123");
}

TEST(AccessGuard, MissingOrWrongTokenIs401OnEveryApiRoute) {
  TestServer t;
  const std::string sid = t.new_session(), s = "/api/sessions/" + sid;
  const std::string host = "Host: " + t.host() + "\r\n";
  const std::pair<const char*, std::string> routes[] = {
      {"GET", "/api/health"},       {"GET", "/api/libraries"}, {"GET", "/api/libraries/testlib/models"},
      {"GET", "/api/libraries/testlib/models/1/mesh"},         {"POST", "/api/sessions"},
      {"GET", s},                   {"DELETE", s},             {"POST", s + "/query?name=a.obj"},
      {"GET", s + "/suggestions"},  {"GET", s + "/export"},    {"POST", s + "/undo"},
      {"GET", "/api/watch"},        {"GET", "/api/watch/events"}, {"GET", "/api/no-such-route"}, {"GET", "/api"}};
  const std::string wrong[] = {"", "Authorization: Bearer wrong-token-0123456789abcdef\r\n",
                               "Authorization: Bearer " + t.token.substr(0, t.token.size() - 1) + "\r\n",
                               "Authorization: Basic " + t.token + "\r\n",
                               "Cookie: inspire_token_" + std::to_string(t.server->port()) + "=nope\r\n",
                               "Cookie: inspire_token_1=" + t.token + "\r\n"};  // another port's cookie
  for (const auto& [method, target] : routes)
    for (const std::string& cred : wrong) expect_refused(request(t, method, target, host + cred, "v 0 0 0\n"), 401, method + (" " + target) + " " + cred);
  // Nothing changed: the session is still there, with no query.
  auto r = t.client->Get(s.c_str());
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_TRUE(json::parse(r->body)["query"].is_null());
  // The static UI needs no token.
  const std::string page = request(t, "GET", "/", host);
  EXPECT_EQ(status_of(page), 200);
  EXPECT_NE(body_of(page).find("Inspire"), std::string::npos);
  EXPECT_EQ(status_of(request(t, "GET", "/assets/app.js", host)), 200);
}

TEST(AccessGuard, BearerTokenWorks) {
  TestServer t;
  auto r = t.client->Get("/api/health");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  const std::string resp = request(t, "GET", "/api/libraries", "Host: " + t.host() + "\r\nAuthorization: bearer " + t.token + "\r\n");
  EXPECT_EQ(status_of(resp), 200) << resp.substr(0, 300);
}

TEST(AccessGuard, UrlTokenIsTradedForAnHttpOnlyStrictCookie) {
  TestServer t;
  const std::string host = "Host: " + t.host() + "\r\n";
  const std::string resp = request(t, "GET", "/?token=" + t.token, host);
  EXPECT_EQ(status_of(resp), 303) << resp;
  const auto header = [&](const std::string& name) {
    const auto p = resp.find("\r\n" + name + ": ");
    return p == std::string::npos ? std::string() : resp.substr(p + name.size() + 4, resp.find("\r\n", p + 2) - p - name.size() - 4);
  };
  EXPECT_EQ(header("Location"), "/");  // the token leaves the address bar
  const std::string cookie = header("Set-Cookie");
  const std::string name = "inspire_token_" + std::to_string(t.server->port());
  EXPECT_EQ(cookie.rfind(name + "=" + t.token + ";", 0), 0u) << cookie;
  EXPECT_NE(cookie.find("HttpOnly"), std::string::npos) << cookie;
  EXPECT_NE(cookie.find("SameSite=Strict"), std::string::npos) << cookie;
  EXPECT_NE(cookie.find("Path=/"), std::string::npos) << cookie;
  EXPECT_EQ(header("Referrer-Policy"), "no-referrer");
  // The cookie opens the API, as the page's fetch and EventSource send it (same origin).
  const std::string with = request(t, "POST", "/api/sessions", host + "Cookie: theme=dark; " + name + "=" + t.token + "\r\n");
  EXPECT_EQ(status_of(with), 201) << with.substr(0, 300);
  // A page under another path keeps its path; a wrong token in the link is refused.
  EXPECT_NE(request(t, "GET", "/assets/app.js?token=" + t.token, host).find("Location: /assets/app.js\r\n"), std::string::npos);
  expect_refused(request(t, "GET", "/?token=0123456789abcdef0123456789abcdef", host), 401, "wrong token in the link");
}

TEST(AccessGuard, WrongHostIs403) {
  TestServer t;
  const std::string auth = "Authorization: Bearer " + t.token + "\r\n";
  const std::string port = std::to_string(t.server->port());
  for (const std::string& h : std::vector<std::string>{"evil.example:" + port, "evil.example", "127.0.0.1", "127.0.0.1:1", "localhost.evil.example:" + port,
                              "127.0.0.1:" + port + "@evil.example", ""}) {
    expect_refused(request(t, "GET", "/api/health", "Host: " + h + "\r\n" + auth), 403, "Host " + h);
    expect_refused(request(t, "GET", "/", "Host: " + h + "\r\n"), 403, "static, Host " + h);
  }
  expect_refused(request(t, "GET", "/api/health", auth), 403, "no Host");
  for (const std::string& h : std::vector<std::string>{"127.0.0.1:" + port, "localhost:" + port, "LOCALHOST:" + port, "[::1]:" + port})
    EXPECT_EQ(status_of(request(t, "GET", "/api/health", "Host: " + h + "\r\n" + auth)), 200) << h;
}

TEST(AccessGuard, ForeignOriginIs403AndNoCorsHeaders) {
  TestServer t;
  const std::string base = "Host: " + t.host() + "\r\nAuthorization: Bearer " + t.token + "\r\n";
  for (const std::string& o : std::vector<std::string>{"http://evil.example", "null", "https://" + t.host(), "http://127.0.0.1:1", "http://localhost"})
    expect_refused(request(t, "GET", "/api/health", base + "Origin: " + o + "\r\n"), 403, "Origin " + o);
  for (const std::string& o : std::vector<std::string>{"http://" + t.host(), "http://localhost:" + std::to_string(t.server->port())}) {
    const std::string resp = request(t, "GET", "/api/health", base + "Origin: " + o + "\r\n");
    EXPECT_EQ(status_of(resp), 200) << o;
  }
  // A preflight gets no permission either; no answer ever carries a CORS header.
  for (const std::string& resp : {request(t, "OPTIONS", "/api/sessions", base + "Origin: http://evil.example\r\nAccess-Control-Request-Method: POST\r\n"),
                                  request(t, "OPTIONS", "/api/sessions", base), request(t, "GET", "/api/health", base),
                                  request(t, "GET", "/", "Host: " + t.host() + "\r\n")}) {
    EXPECT_EQ(resp.find("Access-Control-"), std::string::npos) << resp.substr(0, 400);
    EXPECT_NE(status_of(resp), -1);
  }
}

// What a hostile page can send without a preflight: a text/plain POST. It never gets a session:
// its Origin is foreign (403), through DNS rebinding its Host is too (403), and even when both
// were right it has no cookie: SameSite=Strict keeps the browser from sending it (401).
TEST(AccessGuard, CrossSiteTextPlainPostCreatesNoSession) {
  TestServer t;
  const std::string host = "Host: " + t.host() + "\r\n", text = "Content-Type: text/plain\r\n";
  const std::string port = std::to_string(t.server->port());
  expect_refused(request(t, "POST", "/api/sessions", host + text + "Origin: http://evil.example\r\n", "{}"), 403, "foreign Origin");
  expect_refused(request(t, "POST", "/api/sessions", "Host: evil.example:" + port + "\r\n" + text + "Origin: http://evil.example:" + port + "\r\n", "{}"),
                 403, "DNS rebinding");
  expect_refused(request(t, "POST", "/api/sessions", host + text + "Origin: http://" + t.host() + "\r\n", "{}"), 401, "no cookie");
  EXPECT_EQ(sessions(t), 0);
}

TEST(AccessGuard, ThreeHundredSessionCreationsWithoutTheTokenCreateAndEvictNothing) {
  ServerOptions o;
  o.max_sessions = 16;
  TestServer t(o);
  const std::string mine = t.new_session();
  const std::string port = std::to_string(t.server->port());
  const std::string variants[] = {"Host: " + t.host() + "\r\n",
                                  "Host: " + t.host() + "\r\nContent-Type: text/plain\r\nOrigin: http://evil.example\r\n",
                                  "Host: evil.example:" + port + "\r\n",
                                  "Host: " + t.host() + "\r\nAuthorization: Bearer 0123456789abcdef0123456789abcdef\r\n"};
  std::map<int, int> statuses;
  for (int k = 0; k < 300; ++k) statuses[status_of(request(t, "POST", "/api/sessions", variants[k % 4]))]++;
  EXPECT_EQ(statuses[401] + statuses[403], 300) << "every creation refused";
  EXPECT_EQ(sessions(t), 1);
  auto r = t.client->Get(("/api/sessions/" + mine).c_str());
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200) << "the artist's session is still there";
}

// With the token, the cap holds: beyond max_sessions the token's least recently used session goes
// (a reload of the page makes a new one, and the artist is never locked out by old ones).
TEST(AccessGuard, SessionCapDropsTheTokensLeastRecentlyUsed) {
  ServerOptions o;
  o.max_sessions = 8;
  TestServer t(o);
  std::vector<std::string> ids;
  for (int k = 0; k < 8; ++k) ids.push_back(t.new_session());
  ASSERT_EQ(t.client->Get(("/api/sessions/" + ids[0]).c_str())->status, 200);  // used again: the most recent
  for (int k = 0; k < 4; ++k) ids.push_back(t.new_session());
  EXPECT_EQ(sessions(t), 8);
  EXPECT_EQ(t.client->Get(("/api/sessions/" + ids[0]).c_str())->status, 200);
  for (int k = 1; k <= 4; ++k) EXPECT_EQ(t.client->Get(("/api/sessions/" + ids[static_cast<std::size_t>(k)]).c_str())->status, 404) << k;
  for (int k = 5; k < 12; ++k) EXPECT_EQ(t.client->Get(("/api/sessions/" + ids[static_cast<std::size_t>(k)]).c_str())->status, 200) << k;
}
