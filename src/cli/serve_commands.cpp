// inspire serve
#include <CLI/CLI.hpp>

#include <csignal>
#include <cstdlib>
#include <cstdio>
#include <memory>
#include <thread>

#include "cli/subcommands.h"
#include "core/error.h"
#include "server/client_file.h"
#include "server/server.h"

namespace inspire {

namespace {

struct ServeArgs {
  std::vector<std::string> libraries;
  std::string host = "127.0.0.1";
  int port = 8080;
  std::string web, watch;
  std::string token;        // --token / INSPIRE_TOKEN
  bool token_given = false; // an explicit empty value is refused, not replaced by a random one
  long long max_upload_mb = 64;
  int models = 12;
  bool quiet = false;
  std::size_t warm_up_mb = ServerOptions{}.warm_up_mb;
};

volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

int run_serve(const ServeArgs& a) {
  if (a.token_given && a.token.empty())
    throw InputError("serve: --token is empty; give a token of at least 16 characters, or leave it out for a random one");
  ServerOptions o;
  o.token = a.token;
  for (const auto& l : a.libraries) o.libraries.emplace_back(l);
  o.host = a.host;
  o.port = a.port;
  o.web_root = a.web;
  o.watch_folder = a.watch;
  o.max_upload_bytes = static_cast<std::size_t>(a.max_upload_mb) << 20;
  o.models = a.models;
  o.quiet = a.quiet;
  o.warm_up_mb = a.warm_up_mb;
  Server server(o);
  server.start();
  const ClientFile client_file({{}, server.url(), server.open_url(), server.token(), server.port()});  // removed on return
  if (!client_file.error().empty()) std::fprintf(stderr, "serve: no client file for local tools: %s\n", client_file.error().c_str());
  // The URL carries the token (as Jupyter's does): opening it is all it takes.
  std::printf("inspire serve: open %s  (libraries:", server.open_url().c_str());
  for (const auto& l : a.libraries) std::printf(" %s", l.c_str());
  std::printf("%s%s; Ctrl-C stops)\n", a.watch.empty() ? "" : "; watching ", a.watch.c_str());
  std::fflush(stdout);
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  while (!g_stop) std::this_thread::sleep_for(std::chrono::milliseconds(200));
  std::printf("inspire serve: stopping\n");
  server.stop();
  return 0;
}

}  // namespace

void register_serve_commands(CLI::App& app, Action& action) {
  auto sa = std::make_shared<ServeArgs>();
  CLI::App* s = app.add_subcommand("serve", "Run the interactive tool: a local web UI over the suggestion engine");
  s->add_option("--library,-l", sa->libraries, "Library file (repeat for several libraries)")->required();
  s->add_option("--port,-p", sa->port, "Port (0 = any free port)")->check(CLI::Range(0, 65535));
  s->add_option("--host", sa->host, "Address to bind (default loopback only)");
  s->add_option("--web", sa->web, "Folder of the built web UI (default: <folder of inspire>/web)");
  s->add_option("--watch", sa->watch, "Folder whose mesh files the UI can follow and reload when saved");
  s->add_option("--max-upload-mb", sa->max_upload_mb, "Largest accepted upload in MB")->check(CLI::Range(1, 4096));
  s->add_option("--models", sa->models, "Library models per suggestion page (paper: 12)")->check(CLI::Range(1, 60));
  CLI::Option* token = s->add_option("--token", sa->token,
                                     "Access token (at least 16 of [A-Za-z0-9._~-]; default: a random one per launch, "
                                     "printed in the URL to open)")
                          ->envname("INSPIRE_TOKEN");
  s->add_flag("--quiet", sa->quiet, "No request log");
  s->add_option("--warm-up-mb", sa->warm_up_mb,
                "Read the libraries' local signatures in the background at start, up to this many MB (about 10 "
                "per model; 0: off, each read on first use: slower first pages)")
      ->check(CLI::Range(0, 1 << 20));
  s->callback([&action, sa, token] {
    sa->token_given = token->count() > 0 || std::getenv("INSPIRE_TOKEN") != nullptr;
    action = [sa] { return run_serve(*sa); };
  });
}

}  // namespace inspire
