#include "server/server.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <thread>

#include "core/error.h"
#include "core/printable.h"
#include "server/access_guard.h"
#include "server/server_state.h"

// After Eigen: <httplib.h> pulls in <resolv.h>, whose `_res` macro breaks Eigen's headers.
#include <httplib.h>

#include "server/bounded_http.h"

namespace inspire {
namespace fs = std::filesystem;

// The shared state and handlers (server/server_state.h), the HTTP server and its threads.
struct Server::Impl : ServerState {
  std::unique_ptr<AccessGuard> guard;  // set before serving, then read-only
  std::unique_ptr<BoundedHttpServer> http;
  std::thread thread;
  std::thread warm_thread;  // ServerOptions::warm_up_mb: library after library, until done, over budget or stopping
  int bound_port = 0;
  std::atomic<bool> started{false};
  std::mutex done_mu;
  std::condition_variable done_cv;
  bool done = false;

  void guard_and_errors();
  void routes();
};

// One file per resource (server/routes_*.cpp); the static files last, as they match any path.
void Server::Impl::routes() {
  auto& h = *http;
  register_libraries_routes(h);
  register_sessions_routes(h);
  register_query_routes(h);
  register_suggestions_routes(h);
  register_parts_routes(h);
  register_watch_routes(h);
  register_static_routes(h);
}

// Access (server/access_guard.h) before any route; JSON bodies for every error.
void Server::Impl::guard_and_errors() {
  auto& h = *http;
  h.set_request_guard([this](const httplib::Request& req, httplib::Response& res) {
    const AccessVerdict v = guard->check(req);
    if (v.allowed()) return httplib::Server::HandlerResponse::Unhandled;
    if (v.status == 303) {
      res.status = 303;
      res.set_header("Location", v.location);
      res.set_header("Set-Cookie", v.set_cookie);
      res.set_header("Cache-Control", "no-store");
    } else {
      reply_error(res, v.status, v.message);
    }
    return httplib::Server::HandlerResponse::Handled;
  });
  // No CORS header anywhere; no framing by other pages; the token in a URL is not passed on.
  h.set_default_headers({{"Referrer-Policy", "no-referrer"}, {"X-Content-Type-Options", "nosniff"},
                         {"X-Frame-Options", "DENY"}, {"Content-Security-Policy", "frame-ancestors 'none'"}});

  h.set_exception_handler([this](const httplib::Request& req, httplib::Response& res, std::exception_ptr ep) {
    try {
      std::rethrow_exception(ep);
    } catch (const HttpError& e) {
      reply_error(res, e.status, e.what());
    } catch (const InputError& e) {
      reply_error(res, 400, e.what());
    } catch (const std::exception& e) {
      if (!o.quiet) std::fprintf(stderr, "serve: internal error on %s %s: %s\n", printable(req.method, 16).c_str(),
                                 printable(req.path, 300).c_str(), printable(e.what()).c_str());
      reply_error(res, 500, std::string("internal error: ") + e.what());
    } catch (...) {
      reply_error(res, 500, "internal error");
    }
  });

  h.set_error_handler(httplib::Server::HandlerWithResponse([this](const httplib::Request& req, httplib::Response& res) {
    if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;
    std::string msg = "request failed";
    if (res.status == 404) msg = "not found";
    if (res.status == 405) msg = "method not allowed";
    if (res.status == 413)
      msg = req.get_header_value("Content-Type").find("x-www-form-urlencoded") != std::string::npos
                ? "form-encoded bodies are limited to 8 KB; send the file as application/octet-stream"
                : "the upload is too large (limit " + std::to_string(o.max_upload_bytes >> 20) + " MB); decimate the mesh or split it";
    if (res.status == 411) msg = "send the body with a Content-Length (chunked bodies are not read)";
    if (res.status == 400) msg = "malformed request";
    if (res.status == 414) msg = "the request URI is too long";
    reply_error(res, res.status, msg);
    return httplib::Server::HandlerResponse::Handled;
  }));

  if (!o.quiet)
    h.set_logger([](const httplib::Request& req, const httplib::Response& res) {
      if (res.status >= 400) std::fprintf(stderr, "serve: %d %s %s\n", res.status, printable(req.method, 16).c_str(), printable(req.path, 300).c_str());
    });
}

Server::Server(ServerOptions options) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.o = std::move(options);
  m.guard = std::make_unique<AccessGuard>(m.o.token);  // checks a given token first
  if (m.o.libraries.empty()) throw InputError("serve: give at least one --library");
  for (const auto& p : m.o.libraries) {
    auto l = std::make_unique<Lib>();
    l->path = p;
    LibraryStore store = LibraryStore::open(p, OpenMode::kReadOnly);
    l->sugg = std::make_unique<SuggestionLibrary>(SuggestionLibrary::load(store));
    for (const DamagedModel& d : l->sugg->damaged()) std::fprintf(stderr, "serve: warning: %s\n", printable(d.message).c_str());
    if (const std::string& note = l->sugg->index().graph_note(); !note.empty())
      std::fprintf(stderr, "serve: note: %s\n", printable(note).c_str());  // the stored graph is missing or stale
    if (l->sugg->size() == 0)
      throw InputError(p.string() + ": no model has segments and local signatures yet; run `inspire index` on it again");
    if (auto n = store.meta_get("samples")) l->analyze.sampling.count = std::stoi(*n);
    std::string name = p.stem().string();
    std::erase_if(name, [](char c) { return c == '/' || c == ',' || c == '|' || c == '%' || c == '?' || c == '#'; });
    if (name.empty()) name = "library";
    std::string unique = name;
    for (int k = 2; std::any_of(m.libs.begin(), m.libs.end(), [&](const auto& x) { return x->name == unique; }); ++k)
      unique = name + "-" + std::to_string(k);
    l->name = unique;
    for (int i = 0; i < l->sugg->size(); ++i) l->by_id[l->record(i).id] = i;
    m.libs.push_back(std::move(l));
  }
  m.web_root = m.o.web_root;
  if (m.web_root.empty()) {
    std::error_code ec;
    m.web_root = fs::read_symlink("/proc/self/exe", ec).parent_path() / "web";
  }
  if (!fs::exists(m.web_root / "index.html"))
    throw InputError("serve: the web UI is not built (" + (m.web_root / "index.html").string() + " is missing); run `make web`");
  if (!m.o.watch_folder.empty()) {
    WatchFolderOptions wo;
    wo.folder = m.o.watch_folder;
    wo.interval_s = m.o.watch_interval_s;
    m.watch = std::make_unique<WatchFolder>(wo);
  }
  m.free_slots = m.o.max_compute > 0 ? m.o.max_compute : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  m.tmp_dir = fs::temp_directory_path() / ("inspire-serve-" + std::to_string(::getpid()) + "-" + AccessGuard::random_token().substr(0, 8));
  fs::create_directories(m.tmp_dir);
  fs::permissions(m.tmp_dir, fs::perms::owner_all, fs::perm_options::replace);  // uploads: the user's alone
  HttpLimits hl;
  hl.max_connections = std::max(8, m.o.max_connections);
  hl.head_timeout_s = m.o.head_timeout_s;
  hl.max_body_bytes = m.o.max_upload_bytes;
  m.http = std::make_unique<BoundedHttpServer>(hl);
  m.guard_and_errors();
  m.routes();
}

Server::~Server() {
  stop();
  std::error_code ec;
  fs::remove_all(impl_->tmp_dir, ec);
}

int Server::start() {
  Impl& m = *impl_;
  if (m.started) return m.bound_port;
  m.bound_port = m.http->bind(m.o.host, m.o.port);
  if (m.bound_port <= 0)
    throw InputError("serve: cannot listen on " + m.o.host + ":" + std::to_string(m.o.port) + " (in use? try --port 0)");
  m.guard->listen_on(m.o.host, m.bound_port);
  m.started = true;
  m.thread = std::thread([&m] {
    m.http->listen_after_bind();
    std::lock_guard lock(m.done_mu);
    m.done = true;
    m.done_cv.notify_all();
  });
  if (m.o.warm_up_mb > 0) {
    for (auto& l : m.libs) l->warming = true;
    m.warm_thread = std::thread([&m] {
      const std::size_t budget = m.o.warm_up_mb << 20;
      std::size_t before = 0;  // bytes the libraries warmed earlier hold
      for (auto& l : m.libs) {
        std::size_t now = 0;
        if (before < budget)
          l->sugg->warm_up([&](int done, int, std::size_t bytes) {
            l->warmed = done;
            now = bytes;
            return before + bytes < budget && !m.stopping.load();
          });
        before += now;
        l->warming = false;
      }
    });
  }
  return m.bound_port;
}

void Server::stop() {
  Impl& m = *impl_;
  if (!m.started) return;
  m.stopping = true;
  if (m.watch) m.watch->stop();
  m.http->shutdown();
  if (m.thread.joinable()) m.thread.join();
  if (m.warm_thread.joinable()) m.warm_thread.join();  // stops after the model it is on
  m.started = false;
}

void Server::wait() {
  Impl& m = *impl_;
  std::unique_lock lock(m.done_mu);
  m.done_cv.wait(lock, [&] { return m.done; });
}

int Server::port() const { return impl_->bound_port; }

const std::string& Server::token() const { return impl_->guard->token(); }

std::string Server::open_url() const { return impl_->guard->open_url(); }

std::string Server::url() const {
  const std::string host = impl_->o.host == "0.0.0.0" ? "127.0.0.1" : impl_->o.host;
  return "http://" + host + ":" + std::to_string(impl_->bound_port) + "/";
}

}  // namespace inspire
