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
//                          max_retries, guard_orientation, guard_rules, guard_relations,
//                          key_piece_first, guard_heights, exact_retries, drop_unresolved,
//                          guard_chairs (absent: the model's choice), snap_yaw_deg,
//                          n_objects, condition} -> {layouts, stats: {..., retries,
//                          dropped, unresolved, snapped, tables_added,
//                          classes_redrawn}}
//   POST /api/complete    {scene, resample: [{index, lock: [attr]}], condition, add,
//                          n, ...sampling} -> {layouts, stats}
//   POST /api/query       {scene, object, top, heatmap: {grid, chunk}} -> {classes, heatmap}
//   POST /api/outliers    {scene, fix, fix_attributes, candidates, ...} -> {objects, worst, fix}
//   POST /api/score       {scene} -> {nll, tokens, nll_per_token}
//   POST /api/render      {scene, format: svg|png, size, labels, legend} -> the image
//   POST /api/export      {scene, format: json|glb} -> the file
// Errors: {"error": "<field>: <what>"} with 400 (bad request: malformed JSON, unknown
// field, wrong type, out of bounds, unknown class; cofs::InputError), 404 (unknown
// route), 405 (wrong method), 413 (body too large), 503 (the request's model work,
// waiting for the model included, ran past ApiLimits::request_timeout_s: {"error",
// "timeout_s"}), 500 (anything else).
//
// The timeout is cooperative (sample/deadline.h): handle() gives each request a deadline
// of request_timeout_s from its arrival; the model lock is waited for until then at most
// and the sampler and the heatmap check it between their steps, so a request stops
// within one network pass of its deadline, its lock is released and the server goes on
// serving. A single pass (score, a point query, outlier scores) is not interrupted.
#pragma once

#include <nlohmann/json.hpp>

#include <cstddef>
#include <map>
#include <stdexcept>
#include <string>

#include "sample/deadline.h"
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
  // Seconds a request's model work may take, waiting for the model included (503 past
  // it; `cofs serve --request-timeout`). 60: on the shipped bedroom model with both
  // cores busy, 4 variants take 1-2 s, the largest requests (16 variants with the guard,
  // a 64-cell heatmap) 8.4 s and 2.7 s.
  double request_timeout_s = 60;
  // InputError naming the field and value for a limit out of range.
  void validate() const;
};

class Api {
 public:
  explicit Api(ModelRegistry& models, ApiLimits limits = {});

  Json health() const;
  Json rooms();
  Json floors(const std::map<std::string, std::string>& params);
  // The model routes. `deadline` bounds the model work (DeadlineExceeded past it);
  // handle() passes one of limits().request_timeout_s, a direct call has none.
  Json generate(const Json& req, const Deadline& deadline = {});
  Json complete(const Json& req, const Deadline& deadline = {});
  Json query(const Json& req, const Deadline& deadline = {});
  Json outliers(const Json& req, const Deadline& deadline = {});
  Json score(const Json& req, const Deadline& deadline = {});
  ApiResponse render(const Json& req);
  ApiResponse export_scene(const Json& req);

  // The response of an API route (is_api_path), errors included; never throws. Parses
  // the body of POST routes (at most limits().max_body bytes, else 413), runs the model
  // routes with a deadline of limits().request_timeout_s, maps InputError to 400,
  // HttpError to its status (404 unknown route, 405 wrong method), DeadlineExceeded to
  // 503 and anything else to 500.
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
