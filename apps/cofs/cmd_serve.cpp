// `cofs serve`: the interactive layout editor: an HTTP server with the JSON API of every
// application (src/serve/api.h) and the page in web/. Loopback by default; the models
// are the shipped ones (loaded per room type on first use).
#include <spdlog/spdlog.h>

#include <csignal>
#include <filesystem>
#include <memory>

#include "command.h"
#include "core/error.h"
#include "serve/server.h"

namespace {

using namespace cofs;
namespace fs = std::filesystem;

struct ServeArgs {
  ServerOptions server;
  ApiLimits limits;
  std::string models;
};

Server* g_server = nullptr;  // for the signal handler

void on_signal(int) {
  if (g_server) g_server->stop();
}

// The page: <exe>/../web (the build folder sits in the source tree), else ./web.
std::string default_web_dir() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec && fs::is_regular_file(exe.parent_path().parent_path() / "web" / "index.html")) {
    return (exe.parent_path().parent_path() / "web").string();
  }
  return fs::is_regular_file("web/index.html") ? "web" : "";
}

COFS_COMMAND("serve", "Interactive layout editor in the browser (HTTP server + JSON API)",
             [](CLI::App& app) {
               auto a = std::make_shared<ServeArgs>();
               app.add_option("--host", a->server.host,
                              "address to listen on (loopback by default)")
                   ->capture_default_str();
               app.add_option("--port", a->server.port, "TCP port (0 = any free port)")
                   ->capture_default_str();
               app.add_option("--models", a->models,
                              "folder of <room>.pt models (default: the shipped models/)");
               app.add_option("--web", a->server.web_dir,
                              "folder of the page (default: web/ beside the build folder)");
               app.add_option("--http-threads", a->server.threads, "HTTP worker threads")
                   ->capture_default_str();
               app.add_option("--request-timeout", a->limits.request_timeout_s,
                              "seconds a request's model work may take, waiting for the model "
                              "included (503 past it)")
                   ->capture_default_str();
               return [a]() {
                 a->limits.validate();  // before loading anything
                 if (a->server.web_dir.empty()) a->server.web_dir = default_web_dir();
                 if (a->server.web_dir.empty())
                   spdlog::warn("no web/ folder found: serving the API only (pass --web DIR)");
                 if (!a->models.empty() && !fs::is_directory(a->models))
                   throw InputError("--models: no such folder: " + a->models);
                 ModelRegistry models(a->models.empty() ? std::vector<std::string>{}
                                                        : std::vector<std::string>{a->models});
                 Api api(models, a->limits);
                 Server server(api, a->server);
                 const int port = server.bind();
                 g_server = &server;
                 std::signal(SIGINT, on_signal);
                 std::signal(SIGTERM, on_signal);
                 spdlog::info(
                     "cofs serve: http://{}:{}/ (web: {}; request timeout {} s; Ctrl-C stops)",
                     a->server.host, port, a->server.web_dir.empty() ? "none" : a->server.web_dir,
                     a->limits.request_timeout_s);
                 const bool ok = server.run();
                 g_server = nullptr;
                 spdlog::info("cofs serve: stopped");
                 return ok ? 0 : 1;
               };
             });

}  // namespace
