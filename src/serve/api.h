// The JSON API of `cofs serve`, as plain functions of the request: each handler takes
// the parsed JSON body (or the query parameters) and returns the response, so that tests
// call them without a socket; server.h maps routes onto them.
//
// Routes (POST bodies and responses are JSON objects; scenes are scene JSON objects,
// docs/scene-json.md, where "format"/"version" may be left out):
//   GET  /health          {"status": "ok", ...}
//   GET  /api/rooms       room types, class lists, whether each has a model
//   GET  /api/floors      ?room_type=&n=&seed=  preset synthetic floor plans (scenes)
//   POST /api/generate    {room_type, floor | scene, n, seed, temperature, refresh,
//                          max_retries, n_objects, condition} -> {layouts, stats}
//   POST /api/complete    {scene, resample: [{index, lock: [attr]}], condition, add,
//                          n, ...sampling} -> {layouts, stats}
//   POST /api/query       {scene, object, top, heatmap: {grid, chunk}} -> {classes, heatmap}
//   POST /api/outliers    {scene, fix, fix_attributes, candidates, ...} -> {objects, worst, fix}
//   POST /api/score       {scene} -> {nll, tokens, nll_per_token}
//   POST /api/render      {scene, format: svg|png, size, labels, legend} -> the image
//   POST /api/export      {scene, format: json|glb} -> the file
// Errors: {"error": "<field>: <what>"} with 400 (bad request: malformed JSON, unknown
// field, wrong type, out of bounds, unknown class; cofs::InputError), 404 (unknown
// route), 405 (wrong method), 413 (body too large), 500 (anything else).
#pragma once

#include <nlohmann/json.hpp>

#include <cstddef>
#include <map>
#include <stdexcept>
#include <string>

#include "serve/models.h"

namespace cofs {

using Json = nlohmann::json;

// An error with its HTTP status (404, 405, 413, ...); InputError is 400.
class HttpError : public std::runtime_error {
 public:
  HttpError(int status, const std::string& what) : std::runtime_error(what), status_(status) {}
  int status() const { return status_; }

 private:
  int status_;
};

struct ApiResponse {
  int status = 200;
  std::string body;
  std::string content_type = "application/json";
  std::string filename;  // sent as an attachment when set
};

struct ApiLimits {
  size_t max_body = 1 << 20;  // bytes
  int max_variants = 16;      // n of generate / complete
  int max_candidates = 32;    // outlier fix
  int max_grid = 64;          // heatmap cells along the longer side
  int max_floors = 32;        // /api/floors n
  int max_render_size = 2048;
};

class Api {
 public:
  explicit Api(ModelRegistry& models, ApiLimits limits = {});

  Json health() const;
  Json rooms();
  Json floors(const std::map<std::string, std::string>& params);
  Json generate(const Json& req);
  Json complete(const Json& req);
  Json query(const Json& req);
  Json outliers(const Json& req);
  Json score(const Json& req);
  ApiResponse render(const Json& req);
  ApiResponse export_scene(const Json& req);

  // The response of an API route (is_api_path), errors included; never throws. Parses
  // the body of POST routes (at most limits().max_body bytes, else 413), maps InputError
  // to 400, HttpError to its status (404 unknown route, 405 wrong method) and anything
  // else to 500.
  ApiResponse handle(const std::string& method, const std::string& path, const std::string& body,
                     const std::map<std::string, std::string>& params);
  // True for /health and /api/*: the paths handle() answers (the rest are static files).
  static bool is_api_path(const std::string& path);

  const ApiLimits& limits() const { return limits_; }

 private:
  ModelRegistry& models_;
  ApiLimits limits_;
};

// {"error": message} as a response.
ApiResponse error_response(int status, const std::string& message);

}  // namespace cofs
