// Helpers of the server tests: a server on a free loopback port, in a thread, over a
// registry holding the tiny untrained bedroom model of the sampler tests, with a
// temporary web folder (index.html and a symlink that points out of it); an httplib
// client for it; a second server over any Api (other limits, the same registry); and
// small request bodies.
#pragma once

#include <httplib.h>
#include <torch/torch.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <thread>

#include "sample/sample_test_util.h"
#include "sample/session.h"
#include "serve/server.h"

namespace cofs::test {

namespace fs = std::filesystem;

// A 5 m x 4 m rectangle, as the "floor" of a request.
inline Json test_floor_json() {
  return Json{{"polygons", {{{-2.5, -2.0}, {2.5, -2.0}, {2.5, 2.0}, {-2.5, 2.0}}}},
              {"centroid", {0, 0, 0}}};
}

// A small complete bedroom scene on that floor.
inline Json test_scene_json() {
  return Json{{"room_type", "bedroom"},
              {"scene_id", "test-1"},
              {"floor", test_floor_json()},
              {"objects",
               {{{"class", "double_bed"},
                 {"position", {0.0, 0.45, -1.0}},
                 {"half_size", {0.85, 0.45, 0.95}},
                 {"yaw", 0.0}},
                {{"class", "nightstand"},
                 {"position", {-1.2, 0.27, -1.7}},
                 {"half_size", {0.25, 0.27, 0.21}},
                 {"yaw", 0.0}},
                {{"class", "wardrobe"},
                 {"position", {2.1, 1.1, 0.8}},
                 {"half_size", {0.9, 1.1, 0.3}},
                 {"yaw", -1.5707964}}}}};
}

// A client of a loopback test server, with generous timeouts (sampling is slow on 2 cores).
inline std::unique_ptr<httplib::Client> loopback_client(int port) {
  auto c = std::make_unique<httplib::Client>("127.0.0.1", port);
  c->set_read_timeout(120, 0);
  c->set_write_timeout(30, 0);
  return c;
}

// Runs server.run() in a thread and returns once it accepts connections, so that a stop()
// soon after is not lost (and the destructor's join cannot hang).
inline std::thread serve_in_thread(Server& server) {
  std::thread t([&server] { server.run(); });
  for (int i = 0; i < 5000 && !server.running(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  return t;
}

class TestServer {
 public:
  TestServer() {
    torch::set_num_threads(1);
    web_ = fs::temp_directory_path() / ("cofs_serve_test_" + std::to_string(::getpid()));
    fs::remove_all(web_);
    fs::create_directories(web_ / "js");
    std::ofstream(web_ / "index.html") << "<!doctype html><title>cofs</title>";
    std::ofstream(web_ / "js" / "app.js") << "export {};";
    std::ofstream(web_.parent_path() / (web_.filename().string() + "_secret.txt")) << "secret";
    fs::create_symlink(web_.parent_path() / (web_.filename().string() + "_secret.txt"),
                       web_ / "leak.txt");
    models_.insert("bedroom", make_model_session(tiny_model(), torch::kCPU, "tiny test model"));
    api_ = std::make_unique<Api>(models_);
    ServerOptions o;
    o.port = 0;
    o.web_dir = web_.string();
    o.threads = 6;
    server_ = std::make_unique<Server>(*api_, o);
    port_ = server_->bind();
    thread_ = serve_in_thread(*server_);
  }
  ~TestServer() {
    server_->stop();
    thread_.join();
    std::error_code ec;
    fs::remove_all(web_, ec);
    fs::remove(web_.parent_path() / (web_.filename().string() + "_secret.txt"), ec);
  }
  int port() const { return port_; }
  Api& api() { return *api_; }
  ModelRegistry& models() { return models_; }
  std::unique_ptr<httplib::Client> client() const { return loopback_client(port_); }

 private:
  fs::path web_;
  ModelRegistry models_;
  std::unique_ptr<Api> api_;
  std::unique_ptr<Server> server_;
  int port_ = 0;
  std::thread thread_;
};

// A Server over `api` on a free loopback port (no static files), serving in a thread
// until destroyed: a second server with other limits over a TestServer's registry.
class ApiServer {
 public:
  explicit ApiServer(Api& api) : server_(api, options()) {
    port_ = server_.bind();
    thread_ = serve_in_thread(server_);
  }
  ~ApiServer() {
    server_.stop();
    thread_.join();
  }
  std::unique_ptr<httplib::Client> client() const { return loopback_client(port_); }

 private:
  static ServerOptions options() {
    ServerOptions o;
    o.port = 0;
    o.threads = 4;
    return o;
  }
  Server server_;
  int port_ = 0;
  std::thread thread_;
};

}  // namespace cofs::test
