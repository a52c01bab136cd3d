// API tests of `cofs serve` over loopback HTTP (httplib client) against the tiny model:
// every route answers well-formed JSON (or the file), locked attributes stay exactly,
// bad requests get the right status with a message naming the field, and model work
// past the request timeout gets 503 while the server and the model stay usable.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <future>
#include <iostream>
#include <limits>

#include "core/error.h"

#include "serve/serve_test_util.h"

namespace cofs::test {
namespace {

class ServeApi : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { server_ = new TestServer(); }
  static void TearDownTestSuite() {
    delete server_;
    server_ = nullptr;
  }

  // POST a JSON body; returns (status, parsed body). Fails the test on no answer.
  static std::pair<int, Json> post(const std::string& path, const std::string& body) {
    auto c = server_->client();
    auto r = c->Post(path.c_str(), body, "application/json");
    EXPECT_TRUE(r) << path << ": no answer (" << httplib::to_string(r.error()) << ")";
    if (!r) return {0, Json()};
    Json j = Json::parse(r->body, nullptr, false);
    EXPECT_FALSE(j.is_discarded()) << path << ": not JSON: " << r->body.substr(0, 200);
    return {r->status, j};
  }
  static std::pair<int, Json> post(const std::string& path, const Json& body) {
    return post(path, body.dump());
  }
  static std::pair<int, Json> get(const std::string& path) {
    auto c = server_->client();
    auto r = c->Get(path.c_str());
    EXPECT_TRUE(r) << path << ": no answer";
    if (!r) return {0, Json()};
    Json j = Json::parse(r->body, nullptr, false);
    return {r->status, j};
  }
  // Expects status and an {"error"} containing every fragment.
  static void expect_error(const std::pair<int, Json>& r, int status,
                           std::initializer_list<const char*> fragments) {
    EXPECT_EQ(r.first, status) << r.second.dump();
    ASSERT_TRUE(r.second.is_object() && r.second.contains("error")) << r.second.dump();
    const std::string msg = r.second["error"].get<std::string>();
    for (const char* f : fragments)
      EXPECT_NE(msg.find(f), std::string::npos) << "'" << f << "' not in: " << msg;
  }

  static TestServer* server_;
};

TestServer* ServeApi::server_ = nullptr;

TEST_F(ServeApi, HealthAndRooms) {
  auto [s, j] = get("/health");
  EXPECT_EQ(s, 200);
  EXPECT_EQ(j["status"], "ok");
  auto [s2, rooms] = get("/api/rooms");
  ASSERT_EQ(s2, 200);
  ASSERT_EQ(rooms["rooms"].size(), 4u);
  EXPECT_EQ(rooms["rooms"][0]["name"], "bedroom");
  EXPECT_TRUE(rooms["rooms"][0]["model"]["loaded"].get<bool>());
  EXPECT_FALSE(rooms["rooms"][0]["classes"].empty());
}

TEST_F(ServeApi, FloorsArePresetSyntheticRooms) {
  auto [s, j] = get("/api/floors?room_type=bedroom&n=3&seed=2");
  ASSERT_EQ(s, 200) << j.dump();
  ASSERT_EQ(j["floors"].size(), 3u);
  EXPECT_TRUE(j["floors"][0]["objects"].empty());
  EXPECT_FALSE(j["floors"][0]["floor"]["polygons"].empty());
  expect_error(get("/api/floors?room_type=kitchen"), 400, {"room_type"});
  expect_error(get("/api/floors?room_type=bedroom&n=1000"), 400, {"n", "must be in"});
  expect_error(get("/api/floors?room_type=bedroom&n=x"), 400, {"n", "integer"});
}

TEST_F(ServeApi, GenerateVariants) {
  Json req = {{"room_type", "bedroom"},
              {"floor", test_floor_json()},
              {"n", 3},
              {"seed", 5},
              {"max_retries", 0},
              {"n_objects", 4}};
  auto [s, j] = post("/api/generate", req);
  ASSERT_EQ(s, 200) << j.dump();
  ASSERT_EQ(j["layouts"].size(), 3u);
  for (const auto& l : j["layouts"]) {
    EXPECT_EQ(l["room_type"], "bedroom");
    EXPECT_EQ(l["objects"].size(), 4u);
  }
  // Same seed, same layouts.
  auto [s2, j2] = post("/api/generate", req);
  ASSERT_EQ(s2, 200);
  EXPECT_EQ(j["layouts"], j2["layouts"]);
}

// The guard's switches: guard_rules (the rules checker's overlap / floor tests) is on
// unless the request turns it off, and must be a boolean.
TEST_F(ServeApi, GenerateGuardRulesSwitch) {
  Json req = {{"room_type", "bedroom"},
              {"floor", test_floor_json()},
              {"n", 2},
              {"seed", 3},
              {"max_retries", 4},
              {"n_objects", 5}};
  auto [s_on, on] = post("/api/generate", req);
  ASSERT_EQ(s_on, 200) << on.dump();
  req["guard_rules"] = true;
  auto [s_true, explicit_on] = post("/api/generate", req);
  ASSERT_EQ(s_true, 200);
  EXPECT_EQ(on["layouts"], explicit_on["layouts"]);  // on by default
  req["guard_rules"] = false;
  auto [s_off, off] = post("/api/generate", req);
  ASSERT_EQ(s_off, 200) << off.dump();
  EXPECT_EQ(off["layouts"].size(), 2u);
  req["exact_retries"] = true;  // the guard's retries re-encoding at every token
  auto [s_exact, exact] = post("/api/generate", req);
  ASSERT_EQ(s_exact, 200) << exact.dump();
  EXPECT_EQ(exact["layouts"].size(), 2u);
  req["guard_relations"] = false;  // nor the relation tests (wall, chairs, nightstands)
  auto [s_norel, norel] = post("/api/generate", req);
  ASSERT_EQ(s_norel, 200) << norel.dump();
  EXPECT_EQ(norel["layouts"].size(), 2u);
  req["guard_relations"] = "no";
  expect_error(post("/api/generate", req), 400, {"guard_relations", "true or false"});
  req.erase("guard_relations");
  req["key_piece_first"] = 1;
  expect_error(post("/api/generate", req), 400, {"key_piece_first", "true or false"});
  req.erase("key_piece_first");
  req["guard_heights"] = "off";
  expect_error(post("/api/generate", req), 400, {"guard_heights", "true or false"});
  req.erase("guard_heights");
  req["guard_rules"] = "yes";
  expect_error(post("/api/generate", req), 400, {"guard_rules", "true or false"});
  req.erase("guard_rules");
  req["guard_chairs"] = true;  // the chair-at-table test; absent or null: the model's choice
  auto [s_chairs, chairs] = post("/api/generate", req);
  ASSERT_EQ(s_chairs, 200) << chairs.dump();
  EXPECT_EQ(chairs["layouts"].size(), 2u);
  req["guard_chairs"] = nullptr;
  EXPECT_EQ(post("/api/generate", req).first, 200);
  req["guard_chairs"] = "model";
  expect_error(post("/api/generate", req), 400, {"guard_chairs", "true or false"});
  req.erase("guard_chairs");
  req["snap_yaw_deg"] = 0;  // yaws near the walls' directions are left as drawn
  auto [s_snap, snap] = post("/api/generate", req);
  ASSERT_EQ(s_snap, 200) << snap.dump();
  EXPECT_EQ(snap["stats"]["snapped"], 0);
  req["snap_yaw_deg"] = 50;
  expect_error(post("/api/generate", req), 400, {"snap_yaw_deg"});
}

TEST_F(ServeApi, GenerateWithAttributeCondition) {
  Json req = {{"room_type", "bedroom"},
              {"floor", test_floor_json()},
              {"n", 2},
              {"max_retries", 0},
              {"condition",
               {{"objects", {{{"class", "wardrobe"}}, {{"position", {0.5, nullptr, -0.5}}}}}}}};
  auto [s, j] = post("/api/generate", req);
  ASSERT_EQ(s, 200) << j.dump();
  for (const auto& l : j["layouts"]) {
    EXPECT_EQ(l["objects"][0]["class"], "wardrobe");
    EXPECT_FLOAT_EQ(l["objects"][1]["position"][0].get<float>(), 0.5f);
    EXPECT_FLOAT_EQ(l["objects"][1]["position"][2].get<float>(), -0.5f);
  }
}

TEST_F(ServeApi, CompleteKeepsLockedAttributesExactly) {
  const Json scene = test_scene_json();
  Json req = {
      {"scene", scene},
      {"resample",
       {{{"index", 0}, {"lock", {"position", "class"}}}, {{"index", 2}, {"lock", {"yaw"}}}}},
      {"add", 1},
      {"condition", {{"objects", {{{"class", "nightstand"}}}}}},
      {"n", 2},
      {"seed", 3},
      {"max_retries", 0}};
  auto [s, j] = post("/api/complete", req);
  ASSERT_EQ(s, 200) << j.dump();
  ASSERT_EQ(j["layouts"].size(), 2u);
  for (const auto& l : j["layouts"]) {
    ASSERT_EQ(l["objects"].size(), 5u);
    const Json& bed = l["objects"][0];
    EXPECT_EQ(bed["class"], "double_bed");
    for (int i = 0; i < 3; ++i) {
      EXPECT_EQ(bed["position"][i].get<float>(), scene["objects"][0]["position"][i].get<float>())
          << i;
    }
    EXPECT_EQ(l["objects"][1], scene["objects"][1]);  // not listed: kept whole
    EXPECT_EQ(l["objects"][2]["yaw"].get<float>(), scene["objects"][2]["yaw"].get<float>());
    EXPECT_EQ(l["objects"][3]["class"], "nightstand");
  }
}

TEST_F(ServeApi, QueryClassesAndHeatmap) {
  Json req = {
      {"scene", test_scene_json()}, {"object", {{"position", {1.0, nullptr, 1.0}}}}, {"top", 5}};
  auto [s, j] = post("/api/query", req);
  ASSERT_EQ(s, 200) << j.dump();
  ASSERT_EQ(j["classes"].size(), 5u);
  EXPECT_GE(j["classes"][0]["probability"].get<double>(),
            j["classes"][1]["probability"].get<double>());

  Json hreq = {{"scene", test_scene_json()}, {"heatmap", {{"grid", 6}, {"chunk", 7}}}};
  auto [s2, h] = post("/api/query", hreq);
  ASSERT_EQ(s2, 200) << h.dump();
  const Json& hm = h["heatmap"];
  EXPECT_EQ(hm["nx"], 6);
  EXPECT_GT(hm["cells"].size(), 10u);
  const size_t n_classes = hm["classes"].size();
  for (const auto& c : hm["cells"]) {
    ASSERT_EQ(c["p"].size(), n_classes);
    double sum = 0;
    for (const auto& p : c["p"]) sum += p.get<double>();
    EXPECT_NEAR(sum, 1.0, 0.01);
  }
  // The heatmap varies x and z: a fixed position is refused.
  hreq["object"] = {{"position", {1.0, nullptr, 1.0}}};
  expect_error(post("/api/query", hreq), 400, {"heatmap", "position"});
}

TEST_F(ServeApi, OutliersAndFix) {
  Json req = {{"scene", test_scene_json()}, {"fix", true}, {"candidates", 2}, {"max_retries", 0}};
  auto [s, j] = post("/api/outliers", req);
  ASSERT_EQ(s, 200) << j.dump();
  ASSERT_EQ(j["objects"].size(), 3u);
  EXPECT_LE(j["objects"][0]["log_likelihood"].get<double>(),
            j["objects"][1]["log_likelihood"].get<double>());
  EXPECT_EQ(j["worst"], j["objects"][0]["index"]);
  const int w = j["worst"].get<int>();
  const Json& fixed = j["fix"]["layout"];
  ASSERT_EQ(fixed["objects"].size(), 3u);
  for (int i = 0; i < 3; ++i) {
    if (i != w) {
      EXPECT_EQ(fixed["objects"][i], test_scene_json()["objects"][i]) << i;
    }
  }
  // Only the yaw resampled: class, position and size stay.
  req["fix_attributes"] = {"yaw"};
  auto [s2, j2] = post("/api/outliers", req);
  ASSERT_EQ(s2, 200) << j2.dump();
  const Json scene = test_scene_json();
  const Json& o = j2["fix"]["layout"]["objects"][w];
  const Json& o0 = scene["objects"][w];
  EXPECT_EQ(o["class"], o0["class"]);
  EXPECT_EQ(o["position"], o0["position"]);
  EXPECT_EQ(o["half_size"], o0["half_size"]);
}

TEST_F(ServeApi, ScoreRenderExport) {
  auto [s, j] = post("/api/score", Json{{"scene", test_scene_json()}});
  ASSERT_EQ(s, 200) << j.dump();
  EXPECT_EQ(j["tokens"].get<int>(), 3 * 8);
  EXPECT_TRUE(std::isfinite(j["nll"].get<double>()));
  auto c = server_->client();
  auto svg = c->Post("/api/render", Json{{"scene", test_scene_json()}, {"format", "svg"}}.dump(),
                     "application/json");
  ASSERT_TRUE(svg);
  EXPECT_EQ(svg->status, 200);
  EXPECT_EQ(svg->get_header_value("Content-Type"), "image/svg+xml");
  EXPECT_NE(svg->body.find("<svg"), std::string::npos);
  auto png = c->Post("/api/render", Json{{"scene", test_scene_json()}, {"size", 64}}.dump(),
                     "application/json");
  ASSERT_TRUE(png);
  EXPECT_EQ(png->status, 200);
  EXPECT_EQ(png->body.substr(1, 3), "PNG");
  auto glb = c->Post("/api/export", Json{{"scene", test_scene_json()}, {"format", "glb"}}.dump(),
                     "application/json");
  ASSERT_TRUE(glb);
  EXPECT_EQ(glb->status, 200);
  EXPECT_EQ(glb->body.substr(0, 4), "glTF");
  EXPECT_NE(glb->get_header_value("Content-Disposition").find("test-1.glb"), std::string::npos);
  auto js = c->Post("/api/export", Json{{"scene", test_scene_json()}}.dump(), "application/json");
  ASSERT_TRUE(js);
  EXPECT_EQ(Json::parse(js->body)["format"], "cofs-scene");
}

TEST_F(ServeApi, BadRequestsNameTheField) {
  expect_error(post("/api/generate", std::string("{\"room_type\": \"bedroom\", ")), 400,
               {"body", "not valid JSON"});
  expect_error(post("/api/generate", std::string("[1, 2]")), 400, {"body", "JSON object"});
  expect_error(post("/api/generate", std::string("{\"n\": NaN}")), 400, {"not valid JSON"});
  expect_error(post("/api/generate", std::string(100, '[') + std::string(100, ']')), 400,
               {"nested deeper"});
  Json bad_class = test_scene_json();
  bad_class["objects"][1]["class"] = "spaceship";
  expect_error(post("/api/outliers", Json{{"scene", bad_class}}), 400,
               {"scene", "objects[1].class", "spaceship"});
  expect_error(
      post("/api/generate", Json{{"room_type", "bedroom"}, {"floor", test_floor_json()}, {"n", 0}}),
      400, {"n:", "must be in [1, 16]"});
  expect_error(
      post("/api/generate",
           Json{{"room_type", "bedroom"}, {"floor", test_floor_json()}, {"temperature", "hot"}}),
      400, {"temperature", "number"});
  expect_error(post("/api/generate",
                    Json{{"room_type", "bedroom"}, {"floor", test_floor_json()}, {"seeds", 1}}),
               400, {"seeds", "unknown field"});
  expect_error(post("/api/generate", Json{{"room_type", "garage"}, {"floor", test_floor_json()}}),
               400, {"room_type"});
  expect_error(post("/api/generate", Json{{"room_type", "bedroom"}}), 400, {"floor"});
  Json huge = test_scene_json();
  huge["objects"][0]["position"][0] = 1e300;
  expect_error(post("/api/score", Json{{"scene", huge}}), 400, {"objects[0].position"});
  expect_error(
      post("/api/complete", Json{{"scene", test_scene_json()}, {"resample", {{{"index", 7}}}}}),
      400, {"resample[0].index", "must be in [0, 2]"});
  expect_error(post("/api/complete", Json{{"scene", test_scene_json()},
                                          {"resample", {{{"index", 0}, {"lock", {"colour"}}}}}}),
               400, {"resample[0].lock", "colour"});
  expect_error(
      post("/api/query", Json{{"scene", test_scene_json()}, {"object", {{"class", "sofa_bed"}}}}),
      400, {"object", "sofa_bed"});
  expect_error(post("/api/outliers", Json{{"scene", test_scene_json()}, {"candidates", 1000}}), 400,
               {"candidates"});
  expect_error(post("/api/render", Json{{"scene", test_scene_json()}, {"format", "bmp"}}), 400,
               {"format"});
}

TEST_F(ServeApi, OversizedBodyIs413) {
  std::string body = "{\"pad\": \"" + std::string((1 << 20) + 100, 'x') + "\"}";
  expect_error(post("/api/generate", body), 413, {"body", "limit"});
}

TEST_F(ServeApi, UnknownRoutesAndMethods) {
  expect_error(get("/api/nothing"), 404, {"/api/nothing"});
  expect_error(post("/api/nothing", std::string("{}")), 404, {"no route"});
  expect_error(get("/api/generate"), 405, {"POST"});
  expect_error(get("/no/such/file.js"), 404, {"not found"});
}

TEST_F(ServeApi, StaticFilesCannotEscapeTheWebFolder) {
  auto c = server_->client();
  auto index = c->Get("/");
  ASSERT_TRUE(index);
  EXPECT_EQ(index->status, 200);
  EXPECT_NE(index->body.find("cofs"), std::string::npos);
  auto js = c->Get("/js/app.js");
  ASSERT_TRUE(js);
  EXPECT_EQ(js->status, 200);
  EXPECT_NE(js->get_header_value("Content-Type").find("javascript"), std::string::npos);
  for (const char* p : {"/../CMakeLists.txt", "/js/../../etc/passwd", "/%2e%2e/%2e%2e/etc/passwd",
                        "/leak.txt", "/..%2fetc%2fpasswd", "/js/..%5c..%5cetc"}) {
    auto r = c->Get(p);
    if (!r) continue;  // a refused connection is also fine
    EXPECT_TRUE(r->status == 404 || r->status == 400) << p << " -> " << r->status;
    EXPECT_EQ(r->body.find("secret"), std::string::npos) << p;
    EXPECT_EQ(r->body.find("root:"), std::string::npos) << p;
  }
}

// A floor drawn in the page is sent like a preset ("floor" of generate) and validated by
// the scene reader: what the page draws comes back exactly, a bad polygon is a 400
// naming the polygon and its problem.
TEST_F(ServeApi, DrawnFloorsAreValidatedByTheServer) {
  auto generate = [](const Json& ring) {
    return Json{{"room_type", "bedroom"},
                {"floor", {{"polygons", Json::array({ring})}}},
                {"n", 1},
                {"max_retries", 0}};
  };
  // An L shape as the page sends it: on the 0.25 m grid, counter-clockwise, no centroid.
  const Json l_shape = {{-2.0, -1.5}, {2.0, -1.5}, {2.0, 0.5}, {0.0, 0.5}, {0.0, 1.5}, {-2.0, 1.5}};
  auto [s, j] = post("/api/generate", generate(l_shape));
  ASSERT_EQ(s, 200) << j.dump();
  EXPECT_EQ(j["layouts"][0]["floor"]["polygons"][0], l_shape);
  EXPECT_FALSE(j["layouts"][0]["objects"].empty());
  const Json bowtie = {{-1.0, -1.0}, {1.0, 1.0}, {1.0, -1.0}, {-1.0, 1.0}};
  expect_error(post("/api/generate", generate(bowtie)), 400,
               {"floor.polygons[0]", "self-intersecting"});
  expect_error(post("/api/generate", generate(Json{{0.0, 0.0}, {1.0, 0.0}, {2.0, 0.0}})), 400,
               {"floor.polygons[0]", "zero area"});
  expect_error(post("/api/generate", generate(Json{{0.0, 0.0}, {1.0, 0.0}})), 400,
               {"floor.polygons[0]", "at least 3"});
}

// Model work past the request timeout: a 503 naming the limit, soon after the limit
// (the sampler checks it between token steps); the model lock is free again at once and
// the server goes on answering (health, a one-pass score, a generate).
TEST_F(ServeApi, RequestTimeoutAnswers503AndFreesTheModel) {
  ApiLimits limits;
  limits.request_timeout_s = 0.001;
  Api short_api(server_->models(), limits);
  ApiServer short_server(short_api);
  auto c = short_server.client();
  const Json big = {{"room_type", "bedroom"},
                    {"floor", test_floor_json()},
                    {"n", 16},
                    {"n_objects", 13},
                    {"max_retries", 100}};
  const auto t0 = std::chrono::steady_clock::now();
  auto r = c->Post("/api/generate", big.dump(), "application/json");
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(r);
  const Json j = Json::parse(r->body, nullptr, false);
  expect_error({r->status, j}, 503,
               {"timed out", "limit of 0.001 s", "while sampling", "--request-timeout"});
  EXPECT_DOUBLE_EQ(j["timeout_s"].get<double>(), 0.001);
  EXPECT_EQ(j["during"], "sampling");
  EXPECT_LT(took, 5.0);
  std::cout << "timed-out generate answered 503 in " << took << " s\n";

  // The heatmap checks between its batches (a 64-cell grid is 13 batches of 256 points).
  auto hm =
      c->Post("/api/query", Json{{"scene", test_scene_json()}, {"heatmap", {{"grid", 64}}}}.dump(),
              "application/json");
  ASSERT_TRUE(hm);
  expect_error({hm->status, Json::parse(hm->body, nullptr, false)}, 503,
               {"limit of 0.001 s", "while computing the heatmap"});

  auto h = c->Get("/health");
  ASSERT_TRUE(h);
  EXPECT_EQ(h->status, 200);
  // The lock is free: taken at once with a deadline, a score on the short server (one
  // pass, nothing to interrupt) and a small generate on the main one succeed.
  EXPECT_NO_THROW(
      server_->models().with_model("bedroom", Deadline::after(1.0), [](ModelSession&) {}));
  auto sc = c->Post("/api/score", Json{{"scene", test_scene_json()}}.dump(), "application/json");
  ASSERT_TRUE(sc);
  EXPECT_EQ(sc->status, 200) << sc->body;
  auto [s2, j2] = post(
      "/api/generate",
      Json{{"room_type", "bedroom"}, {"floor", test_floor_json()}, {"n", 1}, {"max_retries", 0}});
  EXPECT_EQ(s2, 200) << j2.dump();
  EXPECT_EQ(j2["layouts"].size(), 1u);
}

// A request queued behind a long one counts its wait against its deadline: with the
// model held, it gets 503 after the limit (not whenever the model frees), while /health
// answers at once; once the model is free the same request succeeds.
TEST_F(ServeApi, RequestQueuedBehindTheModelTimesOut) {
  ApiLimits limits;
  limits.request_timeout_s = 0.3;
  Api short_api(server_->models(), limits);
  ApiServer short_server(short_api);
  auto c = short_server.client();
  // Holds the bedroom model, as a long request would, until released (also on failure).
  struct Holder {
    std::promise<void> held, release;
    std::thread thread;
    explicit Holder(ModelRegistry& models) {
      std::shared_future<void> go = release.get_future().share();
      thread = std::thread([&models, this, go] {
        models.with_model("bedroom", Deadline{}, [&](ModelSession&) {
          held.set_value();
          go.wait();
        });
      });
      held.get_future().wait();
    }
    void free() {
      if (!thread.joinable()) return;
      release.set_value();
      thread.join();
    }
    ~Holder() { free(); }
  } holder(server_->models());

  const std::string score = Json{{"scene", test_scene_json()}}.dump();
  const auto t0 = std::chrono::steady_clock::now();
  auto health = c->Get("/health");
  const double health_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(health);
  EXPECT_EQ(health->status, 200);
  EXPECT_LT(health_s, 1.0);
  const auto t1 = std::chrono::steady_clock::now();
  auto r = c->Post("/api/score", score, "application/json");
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  ASSERT_TRUE(r);
  const Json j = Json::parse(r->body, nullptr, false);
  expect_error({r->status, j}, 503,
               {"limit of 0.3 s", "waiting for the bedroom model", "--request-timeout"});
  EXPECT_GE(took, 0.29);
  EXPECT_LT(took, 5.0);
  std::cout << "queued score answered 503 after " << took << " s (health in " << health_s
            << " s)\n";

  holder.free();
  auto ok = c->Post("/api/score", score, "application/json");
  ASSERT_TRUE(ok);
  EXPECT_EQ(ok->status, 200) << ok->body;
}

TEST(ServeLimits, RequestTimeoutIsValidated) {
  ModelRegistry models;
  for (double bad : {0.0, -1.0, 1e9, std::numeric_limits<double>::quiet_NaN()}) {
    ApiLimits limits;
    limits.request_timeout_s = bad;
    try {
      Api api(models, limits);
      ADD_FAILURE() << "request_timeout_s = " << bad << " was accepted";
    } catch (const InputError& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find("request_timeout_s"), std::string::npos) << msg;
      EXPECT_NE(msg.find("got "), std::string::npos) << msg;
    }
  }
  EXPECT_THROW(Deadline::after(0), InputError);
  EXPECT_FALSE(Deadline{}.expired());
  EXPECT_NO_THROW(Deadline{}.check("anything"));
  const Deadline soon = Deadline::after(1e-3);
  std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_THROW(soon.check("a test"), DeadlineExceeded);
}

TEST_F(ServeApi, HandlersWithoutASocket) {
  Api& api = server_->api();
  const ApiResponse r =
      api.handle("POST", "/api/score", Json{{"scene", test_scene_json()}}.dump(), {});
  EXPECT_EQ(r.status, 200);
  const Json j = api.generate(
      Json{{"room_type", "bedroom"}, {"floor", test_floor_json()}, {"n", 1}, {"max_retries", 0}});
  EXPECT_EQ(j["layouts"].size(), 1u);
  EXPECT_THROW(api.generate(Json{{"n", 1}}), InputError);
  const ApiResponse nf = api.handle("GET", "/api/xyz", "", {});
  EXPECT_EQ(nf.status, 404);
}

}  // namespace
}  // namespace cofs::test
