// `inspire serve`: the interactive tool of the paper (section 4.2, Figure 5, "InspireMe") as a
// local web application. A JSON HTTP API over the engine (query upload, suggestion batches
// streamed as server-sent events model by model, placement, gluing, mirror, remesh, undo /
// redo, feedback, export), per-browser sessions, several libraries at once, a watched folder,
// and the built web UI as static files. Routes: see docs/ARCHITECTURE.md "Server and web UI".
//
// Every bad request gets a 4xx JSON body {"error": "..."}; nothing a client sends stops the
// server. It serves only its own static folder and the models of the libraries it was given
// (by id, never by path). Only the user's own browser and scripts get in (server/access_guard:
// a token per launch, traded for an HttpOnly SameSite=Strict cookie; Host and Origin checked),
// and no client can hold it up (server/bounded_http: timeouts, a connection cap, 413 before
// the body).
#pragma once

#include <cstddef>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace inspire {

struct ServerOptions {
  std::vector<std::filesystem::path> libraries;  // library files (at least one); names are their stems
  std::string host = "127.0.0.1";        // bind address (loopback unless told otherwise)
  int port = 8080;                       // 0 = any free port (read it back with Server::port())
  std::filesystem::path web_root;        // the built web UI; empty = <folder of the executable>/web
  std::filesystem::path watch_folder;    // folder whose mesh files the UI can follow (empty = off)
  std::size_t max_upload_bytes = 64u << 20;  // a larger Content-Length gets 413 before its body is read
  std::string token;                     // the access token (server/access_guard.h); empty = random per launch
  int max_connections = 128;             // connections at once, one worker thread each, made as needed (each
                                         // open event stream holds one); beyond it: 503 and closed at once
  double head_timeout_s = 5;             // a request's line and headers must arrive within this
  int max_compute = 0;                   // suggestion computations at once (0 = hardware threads)
  int max_sessions = 256;                // sessions of the token; beyond it the token's least recently used
                                         // one is dropped (a request without the token never gets this far)
  int models = 12;                       // default models per page (paper: 12)
  double watch_interval_s = 0.5;         // poll period of the watched folder
  bool quiet = false;                    // no request log on stderr
  // On start, one background thread reads the library models' local signatures and makes their
  // segment shapes (SuggestionLibrary::warm_up), library after library, until this many MB of
  // signatures are in memory (about 10 MB per model), so that pages do not wait for first
  // reads; progress in /api/libraries ("warm"). 0: off, all read on first use. Memory and page
  // times with and without it: docs/experiments/server.md#warm_up_mb.
  std::size_t warm_up_mb = 4096;
};

// Owns the loaded libraries, the session registry, the watched folder, the warm-up thread and
// the HTTP server with its worker threads. start() and stop() are called from one controlling thread; requests are
// served concurrently by the worker pool (the libraries are immutable, sessions lock
// themselves, shared caches take their own mutexes).
class Server {
 public:
  // Loads the libraries. Throws InputError for a token that is too short (or has characters
  // other than [A-Za-z0-9._~-]), a missing, damaged or empty library, a watch folder that
  // does not exist, or a web root without index.html.
  explicit Server(ServerOptions options);
  ~Server();  // stops
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  // Binds and serves on a background thread; returns the bound port. Throws InputError when
  // the address cannot be bound.
  int start();
  // Stops accepting, ends open event streams, joins the threads. Idempotent.
  void stop();
  // Blocks until stop() is called from another thread (or the server fails).
  void wait();
  int port() const;
  std::string url() const;       // http://host:port/
  const std::string& token() const;
  std::string open_url() const;  // the URL to open in the browser: http://127.0.0.1:port/?token=...

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace inspire
