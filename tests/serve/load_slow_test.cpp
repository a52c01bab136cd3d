// A bounded load test of `cofs serve` on loopback: 4 concurrent clients for
// $COFS_LOAD_SECONDS (default 5) seconds mixing generate, query, score and malformed
// requests against the tiny model. No 5xx, no lost answer, every valid answer
// well-formed, every malformed one a 4xx with an error message; p50 / p95 latency per
// kind printed. Also: the shipped bedroom model is loaded lazily from a models folder.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <thread>
#include <vector>

#include "serve/serve_test_util.h"

namespace cofs::test {
namespace {

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(q * static_cast<double>(v.size() - 1) + 0.5)];
}

TEST(ServeLoad, FourClientsMixedRequests) {
  TestServer server;
  const char* env = std::getenv("COFS_LOAD_SECONDS");
  const double seconds = env ? std::clamp(std::atof(env), 1.0, 120.0) : 5.0;
  const Json gen = {
      {"room_type", "bedroom"}, {"floor", test_floor_json()}, {"n", 2}, {"max_retries", 2}};
  const Json query = {{"scene", test_scene_json()},
                      {"object", {{"position", {0.5, nullptr, 0.5}}}}};
  const Json heat = {{"scene", test_scene_json()}, {"heatmap", {{"grid", 8}}}};
  const Json score = {{"scene", test_scene_json()}};
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"/api/generate", "{\"room_type\": \"bedroom\""},
      {"/api/generate", "{\"room_type\": \"bedroom\", \"floor\": 3}"},
      {"/api/query", "{\"scene\": {\"room_type\": \"bedroom\", \"floor\": {}, \"objects\": []}}"},
      {"/api/score", "{\"n\": NaN}"},
      {"/api/nothing", "{}"}};
  const char* const kinds[] = {"generate", "query", "heatmap", "score", "malformed"};
  std::mutex mu;
  std::map<std::string, std::vector<double>> latency;
  std::atomic<int> failures{0}, fivexx{0}, total{0};
  std::vector<std::string> messages;
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  std::vector<std::thread> clients;
  for (int t = 0; t < 4; ++t) {
    clients.emplace_back([&, t] {
      auto c = server.client();
      for (int i = 0; std::chrono::steady_clock::now() < end; ++i) {
        const int kind = (i + t) % 5;
        Json g = gen;
        g["seed"] = t * 1000 + i;
        std::string path, body;
        switch (kind) {
          case 0:
            path = "/api/generate", body = g.dump();
            break;
          case 1:
            path = "/api/query", body = query.dump();
            break;
          case 2:
            path = "/api/query", body = heat.dump();
            break;
          case 3:
            path = "/api/score", body = score.dump();
            break;
          default:
            path = bad[static_cast<size_t>(i) % bad.size()].first,
            body = bad[static_cast<size_t>(i) % bad.size()].second;
        }
        const auto t0 = std::chrono::steady_clock::now();
        auto r = c->Post(path.c_str(), body, "application/json");
        const double dt =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        ++total;
        std::string problem;
        if (!r) {
          problem = path + ": no answer";
        } else {
          if (r->status >= 500) ++fivexx;
          const Json j = Json::parse(r->body, nullptr, false);
          if (j.is_discarded()) {
            problem = path + ": not JSON";
          } else if (kind == 4) {
            if (r->status < 400 || r->status >= 500 || !j.contains("error"))
              problem = path + ": " + r->body;
          } else if (r->status != 200) {
            problem = path + ": " + std::to_string(r->status) + " " + r->body;
          } else if (kind == 0 &&
                     (j["layouts"].size() != 2 || j["layouts"][0]["objects"].empty())) {
            problem = "generate: " + r->body.substr(0, 200);
          } else if ((kind == 1 && j["classes"].empty()) ||
                     (kind == 2 && j["heatmap"]["cells"].empty())) {
            problem = "query: " + r->body.substr(0, 200);
          } else if (kind == 3 && !j["nll"].is_number()) {
            problem = "score: " + r->body.substr(0, 200);
          }
        }
        std::lock_guard<std::mutex> lock(mu);
        latency[kinds[kind]].push_back(dt);
        if (!problem.empty()) {
          ++failures;
          if (messages.size() < 5) messages.push_back(problem);
        }
      }
    });
  }
  for (auto& th : clients) th.join();
  for (const auto& m : messages) ADD_FAILURE() << m;
  EXPECT_EQ(failures.load(), 0);
  EXPECT_EQ(fivexx.load(), 0);
  EXPECT_GT(total.load(), 8);
  std::printf("load: 4 clients, %.0f s, %d requests (tiny model)\n", seconds, total.load());
  for (const char* k : kinds) {
    const auto& v = latency[k];
    std::printf("  %-10s n=%4zu  p50 %7.1f ms  p95 %7.1f ms\n", k, v.size(),
                1e3 * percentile(v, 0.5), 1e3 * percentile(v, 0.95));
  }
  // The server still answers.
  auto h = server.client()->Get("/health");
  ASSERT_TRUE(h);
  EXPECT_EQ(h->status, 200);
}

TEST(ServeLoad, ShippedModelIsLoadedLazily) {
  const fs::path dir = fs::path(COFS_SOURCE_DIR) / "models";
  if (!fs::exists(dir / "bedroom.pt")) GTEST_SKIP() << "no shipped model in " << dir;
  torch::set_num_threads(1);
  ModelRegistry models({dir.string()});
  Api api(models);
  EXPECT_FALSE(api.rooms()["rooms"][0]["model"]["loaded"].get<bool>());
  const Json j = api.generate(
      Json{{"room_type", "bedroom"}, {"floor", test_floor_json()}, {"n", 1}, {"seed", 2}});
  ASSERT_EQ(j["layouts"].size(), 1u);
  EXPECT_GE(j["layouts"][0]["objects"].size(), 1u);
  EXPECT_TRUE(api.rooms()["rooms"][0]["model"]["loaded"].get<bool>());
  std::printf("shipped bedroom model: generate n=1 in %.2f s\n", j["seconds"].get<double>());
}

}  // namespace
}  // namespace cofs::test
