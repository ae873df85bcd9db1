// The file a running `inspire serve` leaves for local clients (the Blender add-on,
// blender/inspire_addon): where the server listens and the launch's token, so a client on the
// same machine and account connects without the user pasting the URL. One small JSON file per
// server, readable by the user alone, removed when the server stops.
//
//   <dir>/serve-<port>.json  {"url": "http://127.0.0.1:PORT/", "open_url": ".../?token=T",
//                             "token": T, "port": PORT, "pid": PID}
//
// <dir> is $XDG_RUNTIME_DIR/inspire (a per-user tmpfs folder on systemd machines), else
// $XDG_CONFIG_HOME/inspire/run, else ~/.config/inspire/run. A file left by a killed server
// names a pid that is gone: clients check it (and /api/health) before use.
#pragma once

#include <filesystem>
#include <string>

namespace inspire {

// The folder the client files go to (see above); empty when neither XDG_RUNTIME_DIR,
// XDG_CONFIG_HOME nor HOME is set.
std::filesystem::path default_client_file_dir();

struct ClientFileOptions {
  std::filesystem::path dir;           // empty = default_client_file_dir()
  std::string url;                     // http://host:port/
  std::string open_url;                // the URL with ?token=
  std::string token;
  int port = 0;
};

// Writes the file on construction and removes it on destruction. The folder is made with
// mode 0700 when missing; the file is written under a temporary name created with mode 0600
// (O_EXCL, no symlink followed) and renamed into place. Never throws: when the folder is not
// the user's own, is a symlink, or cannot be written, no file is written and error() says why
// (the server runs on; clients then need the pasted URL). Not thread-safe; one per server.
class ClientFile {
 public:
  explicit ClientFile(const ClientFileOptions& options);
  ~ClientFile();
  ClientFile(const ClientFile&) = delete;
  ClientFile& operator=(const ClientFile&) = delete;

  const std::filesystem::path& path() const { return path_; }  // empty when not written
  const std::string& error() const { return error_; }          // empty when written

 private:
  std::filesystem::path path_;
  std::string error_;
};

}  // namespace inspire
