// Who may use `inspire serve` (issue 27, "Only the user's own browser"): the browser of the
// artist who started it, and their scripts; not a web page they happen to visit.
//
//   - A token per launch, 32 hex digits from the kernel's CSPRNG (getrandom), or the user's
//     (--token / INSPIRE_TOKEN: at least 16 characters of [A-Za-z0-9._~-]). The URL the CLI
//     prints carries it: http://127.0.0.1:PORT/?token=T.
//   - GET of a page with ?token=T is answered 303 to the same page without the token, with the
//     cookie inspire_token_PORT=T; Path=/; HttpOnly; SameSite=Strict (a page elsewhere cannot
//     read it, and the browser does not send it on cross-site requests). A wrong ?token= is 401.
//   - Every /api route needs the token: that cookie, or `Authorization: Bearer T`; 401 without.
//     Compared in constant time. The static UI files need none.
//   - The Host header must name the address served: 127.0.0.1, localhost or [::1] (and the bind
//     address when it is another one), with the port (without it only on port 80); else 403.
//     This defeats DNS rebinding (a hostile name resolved to 127.0.0.1 keeps its own Host).
//   - An Origin header, when there is one, must be http:// + one of those hosts; else 403 (a
//     same-origin GET and a script send none). No CORS header is ever sent, so no other origin
//     may read an answer.
//
// Value type, immutable once listen_on() was called (before serving): check() is const and
// may run on any number of threads at once.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace httplib {
struct Request;
}

namespace inspire {

// What check() decided: allowed (status 0), a redirect with a cookie (status 303), or a refusal
// (401 / 403) with a message for the JSON error body.
struct AccessVerdict {
  int status = 0;
  std::string message;
  std::string location;    // 303: where to
  std::string set_cookie;  // 303: the Set-Cookie value
  bool allowed() const { return status == 0; }
};

// Byte-wise comparison whose time does not depend on where the strings differ.
bool constant_time_equal(std::string_view a, std::string_view b);

class AccessGuard {
 public:
  static constexpr std::size_t kMinTokenLength = 16;
  // 32 hex digits (128 bits) from getrandom (std::random_device if that fails).
  static std::string random_token();
  // Throws InputError naming the problem when `token` is empty, shorter than kMinTokenLength,
  // longer than 256 or has a character outside [A-Za-z0-9._~-].
  static void check_token(const std::string& token);

  // `token` empty = random_token(); otherwise checked (InputError).
  explicit AccessGuard(std::string token);
  // The address and port served (after bind: port 0 becomes the real one).
  void listen_on(const std::string& bind_host, int port);

  const std::string& token() const { return token_; }
  std::string cookie_name() const;                    // inspire_token_<port>
  std::string open_url() const;                       // http://127.0.0.1:PORT/?token=T
  AccessVerdict check(const httplib::Request& req) const;

  bool host_allowed(const std::string& host) const;
  bool origin_allowed(const std::string& origin) const;
  bool has_token(const httplib::Request& req) const;  // Bearer or cookie

 private:
  std::string token_;
  int port_ = 0;
  std::string url_host_ = "127.0.0.1";
  std::vector<std::string> hosts_;  // lower-case "name:port" (and "name" on port 80)
};

}  // namespace inspire
