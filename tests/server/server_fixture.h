// Shared by the server tests (header only; tests/<area>/*_test.cpp are the executables): a
// small indexed library built once per build tree (a file lock makes parallel ctest
// processes wait for the first one), a minimal web root, an in-process server on an
// ephemeral loopback port with a known token, an HTTP client that sends it (Bearer), one that
// does not, and a raw socket for requests no client library would send.
#pragma once

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <nlohmann/json.hpp>
#include <sys/file.h>
#include <sys/socket.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include "library/indexer.h"
#include "server/server.h"
#include "synth/generator.h"

// After Eigen: <httplib.h> pulls in <resolv.h>, whose `_res` macro breaks Eigen's headers.
#include <httplib.h>

namespace inspire::test {

namespace fs = std::filesystem;

// Generated Airplane, Chair and Table models (4 each), indexed with 1500 samples.
inline fs::path server_test_library() {
  const fs::path dir = fs::path(INSPIRE_BINARY_DIR) / "server-test-library-v1";
  fs::create_directories(dir);
  const fs::path lib = dir / "testlib.inspire", done = dir / ".complete";
  const int fd = ::open((dir / ".lock").c_str(), O_CREAT | O_RDWR, 0644);
  ::flock(fd, LOCK_EX);
  if (!fs::exists(done)) {
    GenerateLibraryOptions g;
    g.models_per_class = 4;
    g.classes = {"Airplane", "Chair", "Table"};
    generate_library(dir / "models", g);
    IndexOptions io;
    io.analyze.sampling.count = 1500;
    index_library({dir / "models"}, lib, io);
    std::ofstream(done) << "ok\n";
  }
  ::flock(fd, LOCK_UN);
  ::close(fd);
  return lib;
}

// A web root with an index.html and one asset, plus a secret file beside it (outside).
inline fs::path server_test_web_root() {
  const fs::path base = fs::temp_directory_path() / ("inspire-web-test-" + std::to_string(::getpid()));
  const fs::path root = base / "web";
  fs::create_directories(root / "assets");
  std::ofstream(root / "index.html") << "<!doctype html><title>Inspire</title>";
  std::ofstream(root / "assets" / "app.js") << "console.log('ok');";
  std::ofstream(base / "secret.txt") << "TOP SECRET";
  return root;
}

// The token every TestServer is given (unless its options name another).
inline const std::string kTestToken = "server-test-token-0123456789abcdef";

struct TestServer {
  std::unique_ptr<Server> server;
  std::unique_ptr<httplib::Client> client;  // sends the token (Authorization: Bearer)
  fs::path web;
  std::string token;
  explicit TestServer(ServerOptions o = {}) {
    if (o.libraries.empty()) o.libraries = {server_test_library()};
    web = server_test_web_root();
    o.web_root = web;
    o.port = 0;
    o.quiet = true;
    if (o.token.empty()) o.token = kTestToken;
    token = o.token;
    o.max_upload_bytes = o.max_upload_bytes == (64u << 20) ? (1u << 20) : o.max_upload_bytes;
    server = std::make_unique<Server>(o);
    server->start();
    client = std::make_unique<httplib::Client>("127.0.0.1", server->port());
    client->set_read_timeout(120, 0);
    client->set_bearer_token_auth(token.c_str());
  }
  // A client without the token (a stranger, or a page that has not traded it for the cookie).
  std::unique_ptr<httplib::Client> anonymous() const {
    auto c = std::make_unique<httplib::Client>("127.0.0.1", server->port());
    c->set_read_timeout(30, 0);
    return c;
  }
  std::string host() const { return "127.0.0.1:" + std::to_string(server->port()); }
  ~TestServer() {
    server->stop();
    std::error_code ec;
    fs::remove_all(web.parent_path(), ec);
  }
  nlohmann::json json_of(const httplib::Result& r) const { return nlohmann::json::parse(r->body); }
  std::string new_session() {
    auto r = client->Post("/api/sessions");
    return nlohmann::json::parse(r->body)["session"].get<std::string>();
  }
};

// A loopback TCP connection with receive / send timeouts (seconds); -1 when it fails.
inline int connect_loopback(int port, int timeout_s = 10) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return -1;
  timeval tv{timeout_s, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

// What the server sends on `fd` until it closes or `timeout_s` of silence (SO_RCVTIMEO).
inline std::string read_all(int fd) {
  std::string resp;
  char buf[4096];
  for (ssize_t n; (n = ::recv(fd, buf, sizeof buf, 0)) > 0;) resp.append(buf, static_cast<std::size_t>(n));
  return resp;
}

// Sends `request` verbatim on a new connection (no client-side normalization) and returns
// the whole answer ("" when the connection failed).
inline std::string raw_request(int port, const std::string& request, int timeout_s = 10) {
  const int fd = connect_loopback(port, timeout_s);
  if (fd < 0) return "";
  ::send(fd, request.data(), request.size(), MSG_NOSIGNAL);
  std::string resp = read_all(fd);
  ::close(fd);
  return resp;
}

// Status code of a raw answer ("HTTP/1.1 403 Forbidden..." -> 403), -1 when there is none.
inline int status_of(const std::string& resp) { return resp.size() > 12 && resp.rfind("HTTP/1.", 0) == 0 ? std::atoi(resp.c_str() + 9) : -1; }
inline std::string body_of(const std::string& resp) {
  const auto p = resp.find("\r\n\r\n");
  return p == std::string::npos ? "" : resp.substr(p + 4);
}

// OBJ text of a generated model without the faces of one label (a query missing a part).
inline std::string obj_without(const std::string& cls, int index, const std::string& drop) {
  std::vector<std::string> labels;
  const Mesh m = generate_model(cls, index, 7, &labels);
  std::string s;
  for (int i = 0; i < m.num_vertices(); ++i)
    s += "v " + std::to_string(m.V(i, 0)) + " " + std::to_string(m.V(i, 1)) + " " + std::to_string(m.V(i, 2)) + "\n";
  for (int f = 0; f < m.num_faces(); ++f)
    if (labels[static_cast<std::size_t>(f)] != drop)
      s += "f " + std::to_string(m.F(f, 0) + 1) + " " + std::to_string(m.F(f, 1) + 1) + " " + std::to_string(m.F(f, 2) + 1) + "\n";
  return s;
}

// Parses a text/event-stream body into (event, data) pairs.
inline std::vector<std::pair<std::string, nlohmann::json>> parse_sse(const std::string& body) {
  std::vector<std::pair<std::string, nlohmann::json>> out;
  std::size_t pos = 0;
  while (pos < body.size()) {
    std::size_t end = body.find("\n\n", pos);
    if (end == std::string::npos) end = body.size();
    const std::string block = body.substr(pos, end - pos);
    pos = end + 2;
    std::string ev, data;
    std::size_t lp = 0;
    while (lp < block.size()) {
      std::size_t le = block.find('\n', lp);
      if (le == std::string::npos) le = block.size();
      const std::string line = block.substr(lp, le - lp);
      lp = le + 1;
      if (line.rfind("event: ", 0) == 0) ev = line.substr(7);
      if (line.rfind("data: ", 0) == 0) data += line.substr(6);
    }
    if (!ev.empty()) out.emplace_back(ev, nlohmann::json::parse(data, nullptr, false));
  }
  return out;
}

}  // namespace inspire::test
