// Shared by the server tests (header only; tests/<area>/*_test.cpp are the executables): a
// small indexed library built once per build tree (a file lock makes parallel ctest
// processes wait for the first one), a minimal web root, an in-process server on an
// ephemeral loopback port, and an HTTP client.
#pragma once

#include <fcntl.h>
#include <nlohmann/json.hpp>
#include <sys/file.h>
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

struct TestServer {
  std::unique_ptr<Server> server;
  std::unique_ptr<httplib::Client> client;
  fs::path web;
  explicit TestServer(ServerOptions o = {}) {
    if (o.libraries.empty()) o.libraries = {server_test_library()};
    web = server_test_web_root();
    o.web_root = web;
    o.port = 0;
    o.quiet = true;
    o.max_upload_bytes = o.max_upload_bytes == (64u << 20) ? (1u << 20) : o.max_upload_bytes;
    server = std::make_unique<Server>(o);
    server->start();
    client = std::make_unique<httplib::Client>("127.0.0.1", server->port());
    client->set_read_timeout(120, 0);
  }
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
