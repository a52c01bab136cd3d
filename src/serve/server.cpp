// HTTP routing and static files of `cofs serve` (see server.h).
#include "serve/server.h"

#include <httplib.h>
#include <spdlog/spdlog.h>

#include <fstream>
#include <map>
#include <sstream>

#include "core/error.h"

namespace cofs {

namespace fs = std::filesystem;

namespace {

// Status -> the message of an error answer httplib made itself (no handler ran).
std::string status_message(int status) {
  switch (status) {
    case 400:
      return "bad request";
    case 404:
      return "not found";
    case 405:
      return "method not allowed";
    case 413:
      return "request body too large";
    case 414:
      return "request URI too long";
    default:
      return "HTTP error " + std::to_string(status);
  }
}

void send(httplib::Response& res, const ApiResponse& r) {
  res.status = r.status;
  if (!r.filename.empty())
    res.set_header("Content-Disposition", "attachment; filename=\"" + r.filename + "\"");
  res.set_content(r.body, r.content_type.c_str());
}

}  // namespace

std::optional<fs::path> resolve_static_path(const fs::path& root, const std::string& url_path) {
  if (root.empty() || url_path.empty() || url_path[0] != '/') return std::nullopt;
  if (url_path.find('\0') != std::string::npos || url_path.find('\\') != std::string::npos)
    return std::nullopt;
  std::string rel = url_path.substr(1);
  if (rel.empty() || rel.back() == '/') rel += "index.html";
  for (const auto& part : fs::path(rel)) {
    if (part == "..") return std::nullopt;
  }
  std::error_code ec;
  const fs::path file = fs::canonical(root / rel, ec);
  if (ec) return std::nullopt;
  // Inside root once every symlink is resolved.
  const auto [r_end, f_it] = std::mismatch(root.begin(), root.end(), file.begin(), file.end());
  if (r_end != root.end() || f_it == file.end()) return std::nullopt;
  if (!fs::is_regular_file(file, ec)) return std::nullopt;
  return file;
}

std::string static_content_type(const fs::path& file) {
  static const std::map<std::string, std::string> types = {
      {".html", "text/html; charset=utf-8"},
      {".js", "text/javascript; charset=utf-8"},
      {".mjs", "text/javascript; charset=utf-8"},
      {".css", "text/css; charset=utf-8"},
      {".svg", "image/svg+xml"},
      {".png", "image/png"},
      {".json", "application/json"},
      {".ico", "image/x-icon"}};
  const auto it = types.find(file.extension().string());
  return it == types.end() ? "application/octet-stream" : it->second;
}

Server::Server(Api& api, ServerOptions opts) : api_(api), opts_(std::move(opts)) {
  if (!opts_.web_dir.empty()) {
    std::error_code ec;
    web_root_ = fs::canonical(opts_.web_dir, ec);
    if (ec || !fs::is_directory(web_root_))
      throw InputError("--web: no such folder: " + opts_.web_dir);
  }
  http_ = std::make_unique<httplib::Server>();
  const int threads = std::max(1, opts_.threads);
  http_->new_task_queue = [threads] {
    return new httplib::ThreadPool(static_cast<size_t>(threads));
  };
  // The API answers 413 itself up to 8x its limit (the body read in full, so the client
  // sees the answer); beyond that httplib refuses before reading.
  http_->set_payload_max_length(api_.limits().max_body * 8);
  http_->set_read_timeout(opts_.timeout_s, 0);
  http_->set_write_timeout(opts_.timeout_s, 0);

  auto dispatch = [this](const httplib::Request& req, httplib::Response& res) {
    try {
      if (Api::is_api_path(req.path)) {
        std::map<std::string, std::string> params;
        for (const auto& [k, v] : req.params) params[k] = v;
        const auto t0 = std::chrono::steady_clock::now();
        const ApiResponse r = api_.handle(req.method, req.path, req.body, params);
        spdlog::debug("{} {} -> {} ({:.3f} s)", req.method, req.path, r.status,
                      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
        send(res, r);
        return;
      }
      if (req.method != "GET" && req.method != "HEAD") {
        send(res, error_response(405, req.method + " " + req.path + ": static files take GET"));
        return;
      }
      const auto file = resolve_static_path(web_root_, req.path);
      if (!file) {
        send(res, error_response(404, "not found: " + req.path));
        return;
      }
      std::ifstream in(*file, std::ios::binary);
      std::ostringstream ss;
      ss << in.rdbuf();
      if (!in) {
        send(res, error_response(404, "not found: " + req.path));
        return;
      }
      res.set_header("Cache-Control", "no-cache");
      res.set_content(ss.str(), static_content_type(*file).c_str());
    } catch (const std::exception& e) {
      spdlog::error("{} {}: {}", req.method, req.path, e.what());
      send(res, error_response(500, std::string("internal error: ") + e.what()));
    } catch (...) {
      send(res, error_response(500, "internal error"));
    }
  };
  http_->Get(".*", dispatch);
  http_->Post(".*", dispatch);
  http_->Put(".*", dispatch);
  http_->Delete(".*", dispatch);
  http_->Patch(".*", dispatch);
  http_->Options(".*", dispatch);
  const httplib::Server::HandlerWithResponse on_error = [](const httplib::Request&,
                                                           httplib::Response& res) {
    if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;
    res.set_content(Json{{"error", status_message(res.status)}}.dump(), "application/json");
    return httplib::Server::HandlerResponse::Handled;
  };
  http_->set_error_handler(on_error);
  http_->set_exception_handler(
      [](const httplib::Request&, httplib::Response& res, std::exception_ptr) {
        res.status = 500;
        res.set_content(Json{{"error", "internal error"}}.dump(), "application/json");
      });
}

Server::~Server() {
  stop();
}

int Server::bind() {
  if (opts_.port < 0 || opts_.port > 65535)
    throw InputError("--port must be in [0, 65535], got " + std::to_string(opts_.port));
  if (opts_.port == 0) {
    port_ = http_->bind_to_any_port(opts_.host);
    if (port_ < 0) port_ = 0;
  } else if (http_->bind_to_port(opts_.host, opts_.port)) {
    port_ = opts_.port;
  }
  if (port_ <= 0) {
    throw InputError("cannot listen on " + opts_.host + ":" + std::to_string(opts_.port) +
                     " (address in use, or not an address of this machine)");
  }
  return port_;
}

bool Server::run() {
  return http_->listen_after_bind();
}

void Server::stop() {
  if (http_) http_->stop();
}

bool Server::running() const {
  return http_ && http_->is_running();
}

}  // namespace cofs
