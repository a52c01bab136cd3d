// The HTTP side of `cofs serve` (cpp-httplib): binds (loopback by default), maps /health
// and /api/* onto Api::handle and every other GET onto the static files of the web
// folder, which a request cannot escape (no "..", symlinks resolved and checked). Every
// error answer is a JSON {"error": ...}; a handler never lets an exception out.
#pragma once

#include <cstddef>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include "serve/api.h"

namespace httplib {
class Server;
}

namespace cofs {

struct ServerOptions {
  std::string host = "127.0.0.1";  // loopback only unless asked
  int port = 8080;                 // 0 = any free port
  std::string web_dir;             // static files; empty = none
  int threads = 8;                 // HTTP worker threads
  int timeout_s = 30;              // socket read / write timeout
};

class Server {
 public:
  Server(Api& api, ServerOptions opts);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  // Binds the socket and returns the port (the free one picked for port 0). InputError
  // naming host and port when it cannot.
  int bind();
  // Serves until stop() (call bind() first). Returns false on a socket error.
  bool run();
  void stop();  // from any thread (also a signal handler)
  // Whether run() is accepting connections: a stop() before that is lost (httplib), so
  // whoever starts run() in a thread and may stop it soon waits for this first.
  bool running() const;
  int port() const { return port_; }

 private:
  Api& api_;
  ServerOptions opts_;
  std::filesystem::path web_root_;  // canonical, empty = no static files
  std::unique_ptr<httplib::Server> http_;
  int port_ = 0;
};

// The file a GET of `url_path` serves from `root` (canonical): "/" is index.html; nullopt
// for a path with "..", a NUL or a backslash, one that leaves root once symlinks are
// resolved, or no such regular file.
std::optional<std::filesystem::path> resolve_static_path(const std::filesystem::path& root,
                                                         const std::string& url_path);
// Content-Type by extension (html, js, mjs, css, svg, png, json, ico; else octet-stream).
std::string static_content_type(const std::filesystem::path& file);

}  // namespace cofs
