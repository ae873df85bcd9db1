#include "server/access_guard.h"

#include "core/printable.h"

#include <sys/random.h>

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <cstdio>
#include <random>

#include <httplib.h>

#include "core/error.h"

namespace inspire {

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

bool token_char(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '~' || c == '-';
}

// The value of cookie `name` in a Cookie header ("a=1; b=2"), or "".
std::string_view cookie_value(std::string_view header, std::string_view name) {
  while (!header.empty()) {
    const std::size_t end = header.find(';');
    std::string_view pair = trim(header.substr(0, end));
    header = end == std::string_view::npos ? std::string_view{} : header.substr(end + 1);
    const std::size_t eq = pair.find('=');
    if (eq != std::string_view::npos && trim(pair.substr(0, eq)) == name) return trim(pair.substr(eq + 1));
  }
  return {};
}

bool is_api(const std::string& path) { return path == "/api" || path.rfind("/api/", 0) == 0; }

// A path safe to put back into a Location header as it is; anything else goes to "/".
std::string clean_location(const std::string& path) {
  const bool plain = path.size() < 512 && path.rfind("/", 0) == 0 && path.rfind("//", 0) != 0 &&
                     std::all_of(path.begin(), path.end(), [](char c) { return token_char(c) || c == '/'; });
  return plain ? path : "/";
}

std::string shown(const std::string& s) { return s.size() > 80 ? s.substr(0, 80) + "..." : s; }

}  // namespace

bool constant_time_equal(std::string_view a, std::string_view b) {
  // Lengths are not secret (every token this server makes has 32 digits); contents are.
  const std::string_view other = a.size() == b.size() ? b : a;
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  for (std::size_t i = 0; i < a.size(); ++i)
    diff |= static_cast<unsigned char>(static_cast<unsigned char>(a[i]) ^ static_cast<unsigned char>(other[i]));
  return diff == 0;
}

std::string AccessGuard::random_token() {
  unsigned char bytes[16];
  std::size_t got = 0;
  while (got < sizeof bytes) {
    const ssize_t n = ::getrandom(bytes + got, sizeof bytes - got, 0);
    if (n <= 0) break;
    got += static_cast<std::size_t>(n);
  }
  if (got < sizeof bytes) {
    std::random_device rd;  // the kernel's generator too (/dev/urandom) on Linux
    for (auto& b : bytes) b = static_cast<unsigned char>(rd());
  }
  std::string hex;
  char two[3];
  for (const unsigned char b : bytes) {
    std::snprintf(two, sizeof two, "%02x", b);
    hex += two;
  }
  return hex;
}

void AccessGuard::check_token(const std::string& token) {
  if (token.empty()) throw InputError("serve: the token is empty; give --token a value (or leave it out for a random one)");
  if (token.size() < kMinTokenLength)
    throw InputError("serve: the token is too short (" + std::to_string(token.size()) + " characters; at least " +
                     std::to_string(kMinTokenLength) + "); leave --token out for a random one");
  if (token.size() > 256) throw InputError("serve: the token is too long (at most 256 characters)");
  if (!std::all_of(token.begin(), token.end(), token_char))
    throw InputError("serve: the token may hold only letters, digits and . _ ~ - (it goes into URLs and a cookie)");
}

AccessGuard::AccessGuard(std::string token) : token_(std::move(token)) {
  if (token_.empty()) token_ = random_token();
  check_token(token_);
  listen_on("127.0.0.1", 0);
}

void AccessGuard::listen_on(const std::string& bind_host, int port) {
  port_ = port;
  std::vector<std::string> names = {"127.0.0.1", "localhost", "[::1]"};
  const std::string b = ascii_lower(bind_host);
  if (b == "::1") url_host_ = "[::1]";
  if (b != "0.0.0.0" && b != "::" && b != "127.0.0.1" && b != "localhost" && b != "::1" && !b.empty()) {
    const std::string named = b.find(':') != std::string::npos ? "[" + b + "]" : b;
    names.push_back(named);
    url_host_ = named;
  }
  hosts_.clear();
  for (const auto& n : names) {
    hosts_.push_back(n + ":" + std::to_string(port));
    if (port == 80) hosts_.push_back(n);
  }
}

std::string AccessGuard::cookie_name() const { return "inspire_token_" + std::to_string(port_); }

std::string AccessGuard::open_url() const {
  return "http://" + url_host_ + ":" + std::to_string(port_) + "/?token=" + token_;
}

bool AccessGuard::host_allowed(const std::string& host) const {
  const std::string h = ascii_lower(host);
  return std::find(hosts_.begin(), hosts_.end(), h) != hosts_.end();
}

bool AccessGuard::origin_allowed(const std::string& origin) const {
  const std::string o = ascii_lower(origin);
  return o.rfind("http://", 0) == 0 && host_allowed(o.substr(7));
}

bool AccessGuard::has_token(const httplib::Request& req) const {
  const std::string auth = req.get_header_value("Authorization");
  if (auth.size() > 7 && ascii_lower(auth.substr(0, 7)) == "bearer " && constant_time_equal(trim(auth.substr(7)), token_))
    return true;
  const std::string name = cookie_name();
  for (std::size_t k = 0; k < req.get_header_value_count("Cookie"); ++k) {
    const std::string header = req.get_header_value("Cookie", k);
    if (constant_time_equal(cookie_value(header, name), token_)) return true;
  }
  return false;
}

AccessVerdict AccessGuard::check(const httplib::Request& req) const {
  AccessVerdict v;
  const std::string host = req.get_header_value("Host");
  if (!host_allowed(host)) {
    v.status = 403;
    v.message = "this server answers only requests addressed to it (" + hosts_.front() + "), not to '" + shown(host) + "'";
    return v;
  }
  if (req.has_header("Origin") && !origin_allowed(req.get_header_value("Origin"))) {
    v.status = 403;
    v.message = "requests from other web pages are refused (Origin '" + shown(req.get_header_value("Origin")) + "')";
    return v;
  }
  if (is_api(req.path)) {
    if (!has_token(req)) {
      v.status = 401;
      v.message = "this needs the server's token: open the URL `inspire serve` printed (with ?token=), or send "
                  "'Authorization: Bearer <token>'";
    }
    return v;
  }
  if ((req.method == "GET" || req.method == "HEAD") && req.has_param("token")) {
    if (!constant_time_equal(req.get_param_value("token"), token_)) {
      v.status = 401;
      v.message = "this link's token is not the running server's (each launch makes a new one): open the URL `inspire serve` printed";
      return v;
    }
    v.status = 303;
    v.location = clean_location(req.path);
    v.set_cookie = cookie_name() + "=" + token_ + "; Path=/; HttpOnly; SameSite=Strict";
  }
  return v;
}

}  // namespace inspire
