// The `cofs` executable end to end (whisper.cpp's habit: run the real CLI): exit codes
// and messages for bad options, checked before any model work, the output folder a
// generate run leaves (all its files, no staging leftovers), and a large --num sampled
// in chunks with progress, and --future (3D-FUTURE models in the GLB) on export and
// generate, with its bad paths refused before any work.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <iterator>
#include <random>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;

struct CliRun {
  int rc = -1;
  std::string output;  // stdout and stderr
};

// Runs build/cofs with the shipped models and one torch thread.
CliRun cofs(const std::string& args) {
  const std::string cmd = "COFS_MODELS=" COFS_SOURCE_DIR
                          "/models OMP_NUM_THREADS=1 " COFS_BINARY_DIR "/cofs --threads 1 " +
                          args + " 2>&1";
  CliRun r;
  FILE* p = popen(cmd.c_str(), "r");
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) r.output.append(buf, n);
  const int status = pclose(p);
  r.rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    std::random_device rd;
    dir_ = fs::temp_directory_path() /
           ("cofs-cli-test-" + std::to_string(rd()) + std::to_string(rd()));
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  std::string path(const std::string& rel) const { return (dir_ / rel).string(); }
  size_t entries() const {
    return static_cast<size_t>(
        std::distance(fs::directory_iterator(dir_), fs::directory_iterator()));
  }
  fs::path dir_;
};

// Issue 9: the executable allocates with the malloc the build linked (tcmalloc when
// installed: glibc's heap grew by a third more in batched sampling) and says which.
TEST_F(Cli, ReportsTheMallocItWasLinkedWith) {
  const CliRun r = cofs("generate --room-type bedroom --num 1 --objects 3 --out " + path("g"));
  ASSERT_EQ(r.rc, 0) << r.output;
  EXPECT_NE(r.output.find(std::string("malloc ") + COFS_CLI_MALLOC), std::string::npos) << r.output;
}

// Issue 13: these failed only after sampling (exit 1), some leaving partial output.
TEST_F(Cli, BadOptionsAreExit2BeforeAnyWork) {
  std::ofstream(path("file")) << "x";
  const struct {
    std::string args, message;
  } cases[] = {
      {"--png-size 100000 --out " + path("o"), "--png-size must be in [16, 8192], got 100000"},
      {"--out " + path("file/o"),
       "--out: " + path("file/o") + ": " + path("file") + " is not a folder"},
      {"--out " + path("file"), "--out: " + path("file") + ": exists and is not a folder"},
      {"--seed -1 --out " + path("o"), "--seed: must be >= 0, got -1"},
      {"--objects 0 --out " + path("o"), "--objects must be >= 1, got 0"},
      {"--snap-yaw 50 --out " + path("o"), "snap-yaw must be in [0, 45) degrees, got 50"},
      {"--temperature 0 --out " + path("o"), "temperature must be in (0, 10], got 0"},
  };
  for (const auto& c : cases) {
    const CliRun r = cofs("generate --room-type bedroom " + c.args);
    EXPECT_EQ(r.rc, 2) << c.args << "\n" << r.output;
    EXPECT_NE(r.output.find(c.message), std::string::npos) << c.args << "\n" << r.output;
    EXPECT_EQ(r.output.find("model "), std::string::npos) << "loaded the model first: " << r.output;
    EXPECT_EQ(entries(), 1u) << c.args;  // only "file": no output, no staging folder
  }
  const CliRun complete =
      cofs("complete --scene " COFS_SOURCE_DIR "/examples/bedroom_scene.json --png-size 5 --out " +
           path("o"));
  EXPECT_EQ(complete.rc, 2) << complete.output;
  EXPECT_NE(complete.output.find("--png-size must be in [16, 8192], got 5"), std::string::npos)
      << complete.output;
  // Every command's --seed refuses a negative value (CLI11 would wrap -1 to 2^64 - 1).
  for (const std::string& cmd : std::vector<std::string>{
           "evaluate --model m.pt --data d --out " + path("e"), "bench",
           "synth --room-type bedroom --out " + path("s"), "train --data d --out " + path("t")}) {
    const CliRun r = cofs(cmd + " --seed -1");
    EXPECT_EQ(r.rc, 2) << cmd << "\n" << r.output;
    EXPECT_NE(r.output.find("--seed: must be >= 0, got -1"), std::string::npos) << cmd << "\n"
                                                                                << r.output;
  }
  EXPECT_EQ(entries(), 1u);  // nothing written
}

// The command an evaluation report records is one that runs: flags by name alone (it
// wrote "--no-relations-guard true" before session 22), options with their values.
TEST_F(Cli, EvaluateRecordsACommandLineThatRuns) {
  ASSERT_EQ(cofs("synth --room-type bedroom --rooms 12 --seed 5 --out " + path("d")).rc, 0);
  const std::string args = "evaluate --model " COFS_SOURCE_DIR "/models/bedroom.pt --data " +
                           path("d") +
                           " --split train --max-rooms 3 --max-retries 2 --no-relations-guard "
                           "--keep-unresolved --guard-chairs off --refresh-modes once --no-cas "
                           "--no-nll --timing-rooms 0 --out ";
  const CliRun r = cofs(args + path("e"));
  ASSERT_EQ(r.rc, 0) << r.output;
  std::ifstream in(path("e/report.json"));
  const std::string report(std::istreambuf_iterator<char>(in), {});
  const std::string key = "\"command\": \"cofs ";
  const size_t at = report.find(key);
  ASSERT_NE(at, std::string::npos) << report.substr(0, 400);
  std::string recorded = report.substr(at + key.size());
  recorded = recorded.substr(0, recorded.find('"'));
  EXPECT_NE(recorded.find(" --no-relations-guard --"), std::string::npos) << recorded;
  EXPECT_NE(recorded.find(" --guard-chairs off"), std::string::npos) << recorded;
  EXPECT_EQ(recorded.find(" true"), std::string::npos) << recorded;
  // The command as typed, global options too (cofs() puts --threads 1 first).
  const std::string global = "--threads 1 ";
  ASSERT_EQ(recorded.rfind(global, 0), 0u) << recorded;
  // Run again as recorded, into another folder (cofs() adds the global option back).
  std::string again = recorded.substr(global.size());
  again.replace(again.find(path("e")), path("e").size(), path("f"));
  const CliRun r2 = cofs(again);
  EXPECT_EQ(r2.rc, 0) << again << "\n" << r2.output;
  EXPECT_TRUE(fs::exists(path("f/report.json")));
}

TEST_F(Cli, GenerateWritesTheWholeBatchAndNoLeftovers) {
  std::ofstream(path("file")) << "x";
  fs::create_directories(path("out"));
  std::ofstream(path("out/keep.txt")) << "x";
  const CliRun r =
      cofs("generate --room-type bedroom --num 2 --objects 3 --seed 4 --out " + path("out"));
  ASSERT_EQ(r.rc, 0) << r.output;
  for (const char* f :
       {"keep.txt", "layout_0.json", "layout_0.png", "layout_1.json", "layout_1.png"}) {
    EXPECT_TRUE(fs::exists(dir_ / "out" / f)) << f;
  }
  EXPECT_EQ(entries(), 2u);  // "file" and "out": the staging folder is gone
}

// query and outliers check their options before loading the model, like generate.
TEST_F(Cli, QueryAndOutlierOptionsAreExit2BeforeAnyWork) {
  const std::string scene = "--scene " COFS_SOURCE_DIR "/examples/bedroom_scene.json ";
  const struct {
    std::string args, message;
  } cases[] = {
      {"query " + scene + "--heatmap argmax --grid 2 --out " + path("h.png"),
       "--grid must be in [4, 256], got 2"},
      {"query " + scene + "--heatmap argmax --position 1,1 --out " + path("h.png"),
       "--heatmap: the position is what the heatmap varies; drop --position"},
      {"query " + scene + "--heatmap argmax", "--heatmap needs --out FILE.png"},
      {"outliers " + scene + "--fix-attributes colour",
       "--fix-attributes: unknown attribute 'colour' (use class, position, size, yaw, all)"},
  };
  for (const auto& c : cases) {
    const CliRun r = cofs(c.args);
    EXPECT_EQ(r.rc, 2) << c.args << "\n" << r.output;
    EXPECT_NE(r.output.find(c.message), std::string::npos) << c.args << "\n" << r.output;
    EXPECT_EQ(r.output.find("model "), std::string::npos) << "loaded the model first: " << r.output;
    EXPECT_EQ(entries(), 0u) << c.args;
  }
}

// Issue 13: a large --num is sampled in chunks (sample/chunked.h), with progress on stderr.
TEST_F(Cli, GenerateManyLayoutsInChunks) {
  const CliRun r =
      cofs("generate --room-type bedroom --refresh once --num 40 --objects 2 --no-png --out " +
           path("out"));
  ASSERT_EQ(r.rc, 0) << r.output;
  EXPECT_NE(r.output.find("sampling: 40/40"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("40 layouts, 80 objects"), std::string::npos) << r.output;
  for (int i = 0; i < 40; ++i) {
    EXPECT_TRUE(fs::exists(dir_ / "out" / ("layout_" + std::to_string(i) + ".json"))) << i;
  }
  // Issue 12: --shard 1/2 writes chunk 1 (layouts 32-39) alone, byte for byte the whole
  // run's; shard 0/2 the rest.
  for (const char* shard : {"0/2", "1/2"}) {
    const std::string out = std::string("shard") + shard[0];
    const CliRun s =
        cofs("generate --room-type bedroom --refresh once --num 40 --objects 2 --no-png --shard " +
             std::string(shard) + " --out " + path(out));
    ASSERT_EQ(s.rc, 0) << s.output;
    const int lo = shard[0] == '0' ? 0 : 32, hi = shard[0] == '0' ? 32 : 40;
    for (int i = 0; i < 40; ++i) {
      const fs::path f = dir_ / out / ("layout_" + std::to_string(i) + ".json");
      ASSERT_EQ(fs::exists(f), i >= lo && i < hi) << shard << " " << i;
      if (i >= lo && i < hi) {
        std::ifstream a(f), b(dir_ / "out" / f.filename());
        const std::string ta((std::istreambuf_iterator<char>(a)), {}),
            tb((std::istreambuf_iterator<char>(b)), {});
        EXPECT_EQ(ta, tb) << f;
      }
    }
  }
  const CliRun bad = cofs("generate --room-type bedroom --shard 2/2 --out " + path("bad"));
  EXPECT_EQ(bad.rc, 2);
  EXPECT_NE(bad.output.find("--shard must be I/N with 0 <= I < N"), std::string::npos)
      << bad.output;
}

// Issue 11: export --future swaps boxes for the fixture's 3D-FUTURE models; generate
// --future implies --glb; bad paths are exit 2 naming them, before any work.
TEST_F(Cli, FutureFurnitureInGlb) {
  const std::string future = COFS_FIXTURES "/3dfront/future";
  const std::string scene = COFS_SOURCE_DIR "/examples/bedroom_scene.json";
  const std::string cache = " --future-cache " + path("cache/bounds.tsv");
  const CliRun ex =
      cofs("export " + scene + " -o " + path("s.glb") + " --future " + future + cache);
  ASSERT_EQ(ex.rc, 0) << ex.output;
  // double_bed, two nightstands and the wardrobe have models; tv_stand, dressing_table,
  // dressing_chair and ceiling_lamp have none in the fixture.
  EXPECT_NE(ex.output.find(
                "furniture: 4 of 8 objects as 3D-FUTURE models (3 models, 0 textured); 4 boxes"),
            std::string::npos)
      << ex.output;
  EXPECT_TRUE(fs::is_regular_file(path("s.glb")));
  EXPECT_TRUE(fs::is_regular_file(path("cache/bounds.tsv")));

  const struct {
    std::string args, message;
  } cases[] = {
      {"export " + scene + " -o " + path("x.glb") + " --future " + path("nope"),
       path("nope") + ": not a folder"},
      {"export " + scene + " -o " + path("x.glb") + " --future " + future + " --model-info " +
           path("mi.json"),
       path("mi.json")},
      {"export " + scene + " -o " + path("x.json") + " --future " + future,
       "--future: 3D-FUTURE models go into a .glb output"},
      {"export " + scene + " -o " + path("x.glb") + " --future " + future + " --future-fit stretch",
       "--future-fit: unknown furniture fit 'stretch'"},
      {"generate --room-type bedroom --out " + path("o") + " --future " + path("nope"),
       path("nope") + ": not a folder"},
  };
  for (const auto& c : cases) {
    const CliRun r = cofs(c.args);
    EXPECT_EQ(r.rc, 2) << c.args << "\n" << r.output;
    EXPECT_NE(r.output.find(c.message), std::string::npos) << c.args << "\n" << r.output;
    EXPECT_EQ(r.output.find("model "), std::string::npos) << "loaded the model first: " << r.output;
    EXPECT_FALSE(fs::exists(path("x.glb")) || fs::exists(path("x.json")) || fs::exists(path("o")));
  }

  const CliRun gen = cofs("generate --room-type bedroom --objects 3 --seed 2 --no-png --out " +
                          path("gen") + " --future " + future + cache);
  ASSERT_EQ(gen.rc, 0) << gen.output;
  EXPECT_TRUE(fs::is_regular_file(dir_ / "gen" / "layout.glb"));  // --future implies --glb
  EXPECT_NE(gen.output.find("furniture: "), std::string::npos) << gen.output;
}

}  // namespace

namespace {

// The options of a seeded raw `generate` of 5 objects, up to the output folder.
const std::string kSampleArgs = " --objects 5 --max-retries 0 --seed 3 --no-png --out ";

// The "objects" part of layout.json of that `generate` with `model` into `dir` (what
// differs between two models' samples), or what went wrong.
std::string sampled_objects(const std::string& model, const std::string& dir) {
  const CliRun g = cofs("generate --model " + model + kSampleArgs + dir);
  if (g.rc != 0) return "generate failed: " + g.output;
  std::ifstream in(dir + "/layout.json");
  const std::string json(std::istreambuf_iterator<char>(in), {});
  const size_t at = json.find("\"objects\"");
  return at == std::string::npos ? "no objects in: " + json : json.substr(at);
}

// `cofs strip`: a weights-only copy that loads and samples like the original, and it
// refuses to overwrite its own input.
TEST_F(Cli, StripWritesAWeightsOnlyCopyThatSamplesTheSame) {
  const std::string model = COFS_SOURCE_DIR "/models/bedroom.pt";
  const CliRun s = cofs("strip " + model + " -o " + path("copy.pt"));
  ASSERT_EQ(s.rc, 0) << s.output;
  ASSERT_TRUE(fs::exists(path("copy.pt")));
  const CliRun self = cofs("strip " + path("copy.pt") + " -o " + path("copy.pt"));
  EXPECT_EQ(self.rc, 2) << self.output;
  EXPECT_NE(self.output.find("is the input checkpoint itself"), std::string::npos) << self.output;
  const std::string a = sampled_objects(model, path("a"));
  EXPECT_EQ(a.rfind("\"objects\"", 0), 0u) << a;
  EXPECT_EQ(a, sampled_objects(path("copy.pt"), path("b")));
  const CliRun missing = cofs("strip " + path("nope.pt") + " -o " + path("x.pt"));
  EXPECT_EQ(missing.rc, 2) << missing.output;
  // --live needs a run with a weight average (train.Trainer.WeightAverage* checks the rest).
  const CliRun live = cofs("strip --live " + model + " -o " + path("live.pt"));
  EXPECT_EQ(live.rc, 2) << live.output;
  EXPECT_NE(live.output.find("has no live weights"), std::string::npos) << live.output;
  EXPECT_FALSE(fs::exists(path("live.pt")));
  // --guard-chairs records the model's default of the chair-at-table test in the copy.
  ASSERT_EQ(cofs("strip --half --guard-chairs on " + model + " -o " + path("chairs.pt")).rc, 0);
  const CliRun info = cofs("inspect --json " + path("chairs.pt"));
  ASSERT_EQ(info.rc, 0) << info.output;
  EXPECT_NE(info.output.find("\"guard_chairs\":true"), std::string::npos) << info.output;
  // Each strip appends its own command to the copy's derived_by (session 32): the chairs
  // copy stripped again records both, oldest first, after the input's own.
  ASSERT_EQ(cofs("strip --fit-weight-scale 1.5 " + path("chairs.pt") + " -o " + path("fw.pt")).rc,
            0);
  const std::string chained = cofs("inspect --json " + path("fw.pt")).output;
  // The command as typed (session 33: main records argv; the tests run `cofs --threads 1`).
  const size_t first = chained.find("\"cofs --threads 1 strip --half --guard-chairs on " + model);
  const size_t second =
      chained.find("\"cofs --threads 1 strip --fit-weight-scale 1.5 " + path("chairs.pt") + " -o ");
  EXPECT_NE(first, std::string::npos) << chained;
  EXPECT_NE(second, std::string::npos) << chained;
  EXPECT_LT(first, second) << chained;
  // An argument the shell would split is recorded in single quotes, as typed back.
  ASSERT_EQ(cofs("strip " + path("chairs.pt") + " -o '" + path("sp ace.pt") + "'").rc, 0);
  const std::string quoted = cofs("inspect --json '" + path("sp ace.pt") + "'").output;
  EXPECT_NE(quoted.find(" -o '" + path("sp ace.pt") + "'\""), std::string::npos) << quoted;
  const CliRun bad = cofs("strip --guard-chairs yes " + model + " -o " + path("y.pt"));
  EXPECT_EQ(bad.rc, 2) << bad.output;
  EXPECT_NE(bad.output.find("model, on or off"), std::string::npos) << bad.output;
  const CliRun bad_gen =
      cofs("generate --model " + model + " --guard-chairs 1" + kSampleArgs + path("c"));
  EXPECT_EQ(bad_gen.rc, 2) << bad_gen.output;
  EXPECT_NE(bad_gen.output.find("--guard-chairs"), std::string::npos) << bad_gen.output;
}

// `cofs strip --fit-footprint-quantile Q --data DIR` (session 30): the class fit term's
// footprints re-measured at quantile Q of DIR's training rooms, recorded in the copy, and
// the copy samples other positions; bad combinations are refused before any work. Also
// --fit-footprint-class (one class at its own quantiles) and --fit-weight-scale (session 31).
TEST_F(Cli, StripRemeasuresTheClassFitFootprints) {
  const std::string model = COFS_SOURCE_DIR "/models/bedroom.pt";
  ASSERT_EQ(cofs("synth --room-type bedroom --rooms 40 --seed 5 --out " + path("d")).rc, 0);
  const CliRun s = cofs("strip --half --fit-footprint-quantile 0.95 --data " + path("d") + " " +
                        model + " -o " + path("fp.pt"));
  ASSERT_EQ(s.rc, 0) << s.output;
  EXPECT_NE(s.output.find("footprint double_bed: half sizes"), std::string::npos) << s.output;
  const CliRun info = cofs("inspect --json " + path("fp.pt"));
  ASSERT_EQ(info.rc, 0) << info.output;
  EXPECT_NE(info.output.find("\"class_footprint_quantile\":0.95"), std::string::npos)
      << info.output;
  // The depths at their own quantile: the double bed as wide as above, less deep.
  const CliRun z = cofs(
      "strip --fit-footprint-quantile 0.95 --fit-footprint-quantile-z 0.05 "
      "--data " +
      path("d") + " " + model + " -o " + path("fpz.pt"));
  ASSERT_EQ(z.rc, 0) << z.output;
  auto bed = [](const std::string& log) {  // the new half sizes "x z" of the double bed
    const size_t at = log.find("footprint double_bed: half sizes");
    const size_t arrow = log.find("-> ", at);
    if (at == std::string::npos || arrow == std::string::npos) return std::pair{0.0, 0.0};
    double hx = 0, hz = 0;
    std::sscanf(log.c_str() + arrow, "-> %lf x %lf", &hx, &hz);
    return std::pair{hx, hz};
  };
  const auto [wide_x, wide_z] = bed(s.output);
  const auto [z_x, z_z] = bed(z.output);
  EXPECT_GT(wide_x, 0.5);
  EXPECT_EQ(z_x, wide_x);
  EXPECT_LT(z_z, wide_z - 0.01) << z.output;
  EXPECT_NE(
      cofs("inspect --json " + path("fpz.pt")).output.find("\"class_footprint_quantile_z\":0.05"),
      std::string::npos);
  // One class at its own quantiles: the double bed's depth at 0.05, the others as above.
  const CliRun own = cofs(
      "strip --fit-footprint-quantile 0.95 --fit-footprint-class double_bed=0.95,0.05 --data " +
      path("d") + " " + model + " -o " + path("fpc.pt"));
  ASSERT_EQ(own.rc, 0) << own.output;
  EXPECT_EQ(bed(own.output), bed(z.output));
  // One value per --fit-footprint-class: the checkpoint may follow it (session 33).
  const CliRun later =
      cofs("strip --fit-footprint-quantile 0.95 --data " + path("d") +
           " --fit-footprint-class double_bed=0.95,0.05 " + model + " -o " + path("fpc2.pt"));
  ASSERT_EQ(later.rc, 0) << later.output;
  EXPECT_EQ(bed(later.output), bed(own.output));
  const auto stand = [](const std::string& log) {  // the nightstand's line
    const size_t at = log.find("footprint nightstand:");
    return at == std::string::npos ? std::string() : log.substr(at, log.find('\n', at) - at);
  };
  EXPECT_EQ(stand(own.output), stand(s.output));
  EXPECT_FALSE(stand(own.output).empty()) << own.output;
  EXPECT_NE(cofs("inspect --json " + path("fpc.pt"))
                .output.find("\"class_footprint_quantile_by_class\":{\"double_bed\":[0.95,0.05]}"),
            std::string::npos);
  // --fit-weight-scale (session 31): the learnt fit_scale times S, the footprints as they were.
  const CliRun fw = cofs("strip --fit-weight-scale 2 " + model + " -o " + path("fw.pt"));
  ASSERT_EQ(fw.rc, 0) << fw.output;
  double before = 0, after = 0;
  const size_t at = fw.output.find("fit_scale: ");
  ASSERT_NE(at, std::string::npos) << fw.output;
  ASSERT_EQ(std::sscanf(fw.output.c_str() + at, "fit_scale: %lf -> %lf", &before, &after), 2);
  EXPECT_GT(before, 0.1);
  EXPECT_NEAR(after, 2.0 * before, 1e-3) << fw.output;
  const std::string a = sampled_objects(model, path("a"));
  const std::string b = sampled_objects(path("fp.pt"), path("b"));
  EXPECT_NE(sampled_objects(path("fw.pt"), path("w")), a);
  ASSERT_EQ(a.rfind("\"objects\"", 0), 0u) << a;
  ASSERT_EQ(b.rfind("\"objects\"", 0), 0u) << b;
  EXPECT_NE(a, b);
  // A model without the class fit term: one step of the embedded configuration (every shipped
  // model has the term since session 30).
  const CliRun run = cofs("train --config " COFS_SOURCE_DIR "/configs/embedded.yaml --data " +
                          path("d") + " --out " + path("run") + " --max-steps 1");
  ASSERT_EQ(run.rc, 0) << run.output;
  // --angle-fit-weight-scale (session 34): the yaw fit's scale times S, on a one-step model
  // with it, and the copy samples (sample.SamplerCache.SameLayoutsWithAndWithoutCacheWithAngleFit:
  // the scale turns the objects).
  const CliRun yaw_run =
      cofs("train --config " COFS_SOURCE_DIR "/configs/embedded.yaml --data " + path("d") +
           " --out " + path("yawrun") +
           " --max-steps 1 --set network.occupancy=true --set network.angle_fit=true --set "
           "network.angle_fit_walls=wall_standing");
  ASSERT_EQ(yaw_run.rc, 0) << yaw_run.output;
  // The trainer writes the wall classes' table (session 36): one flag per class.
  const CliRun yaw_meta = cofs("inspect " + path("yawrun/last.pt"));
  EXPECT_NE(yaw_meta.output.find("\"angle_fit_walls\": \"wall_standing\""), std::string::npos)
      << yaw_meta.output;
  EXPECT_NE(yaw_meta.output.find("\"angle_fit_wall_classes\": [\n"), std::string::npos)
      << yaw_meta.output;  // not empty
  const CliRun aw =
      cofs("strip --angle-fit-weight-scale 8 " + path("yawrun/last.pt") + " -o " + path("aw.pt"));
  ASSERT_EQ(aw.rc, 0) << aw.output;
  const size_t at_a = aw.output.find("angle_fit.scale: ");
  ASSERT_NE(at_a, std::string::npos) << aw.output;
  ASSERT_EQ(std::sscanf(aw.output.c_str() + at_a, "angle_fit.scale: %lf -> %lf", &before, &after),
            2);
  EXPECT_NEAR(after, 8.0 * before, 1e-3) << aw.output;
  EXPECT_EQ(sampled_objects(path("aw.pt"), path("aws")).rfind("\"objects\"", 0), 0u);
  // Strips `args` into NAME.pt (its run in *copy); the copy's metadata has each of `meta` and
  // the copy samples. Called through ASSERT_NO_FATAL_FAILURE: a failed strip stops the test.
  auto strip_checked = [&](const std::string& args, const std::string& name,
                           std::initializer_list<std::string> meta, CliRun* copy) {
    *copy = cofs("strip " + args + " -o " + path(name + ".pt"));
    ASSERT_EQ(copy->rc, 0) << copy->output;
    const CliRun meta_out = cofs("inspect " + path(name + ".pt"));
    for (const std::string& m : meta) {
      EXPECT_NE(meta_out.output.find(m), std::string::npos) << m << "\n" << meta_out.output;
    }
    EXPECT_EQ(sampled_objects(path(name + ".pt"), path(name + "s")).rfind("\"objects\"", 0), 0u);
  };
  // --angle-fit-overlap on (session 35): the config flag (and its weight, else the copy would
  // not load) in the copy, which samples; off drops them again.
  CliRun ov, ov_off, drop, add, walls;
  ASSERT_NO_FATAL_FAILURE(strip_checked(
      "--angle-fit-overlap on --angle-fit-overlap-weight-scale 3 " + path("yawrun/last.pt"), "ov",
      {"\"angle_fit_overlap\": true"}, &ov));
  EXPECT_NE(ov.output.find("angle_fit.overlap_scale: 1.0000 -> 3.0000"), std::string::npos)
      << ov.output;
  ASSERT_NO_FATAL_FAILURE(strip_checked("--angle-fit-overlap off " + path("ov.pt"), "ovoff",
                                        {"\"angle_fit_overlap\": false"}, &ov_off));
  // --angle-fit off drops the yaw fit (the shipped bedroom has it since session 35), on adds it
  // back untrained (scale 1); weight scale 0 leaves the overlap term alone.
  ASSERT_NO_FATAL_FAILURE(strip_checked("--angle-fit off " + model, "noyaw",
                                        {"\"angle_fit\": false", "\"angle_fit_overlap\": false"},
                                        &drop));
  ASSERT_NO_FATAL_FAILURE(strip_checked(
      "--angle-fit on --angle-fit-weight-scale 0 --angle-fit-overlap on " + path("noyaw.pt"), "add",
      {"\"angle_fit\": true"}, &add));
  EXPECT_NE(add.output.find("angle_fit.scale: 1.0000 -> 0.0000"), std::string::npos) << add.output;
  // --angle-fit-walls wall_standing (session 36): the wall part for beds and wall furniture
  // only, its class table in the copy, which samples.
  ASSERT_NO_FATAL_FAILURE(strip_checked("--angle-fit-walls wall_standing " + path("add.pt"),
                                        "walls", {"\"angle_fit_walls\": \"wall_standing\""},
                                        &walls));
  EXPECT_NE(walls.output.find("angle_fit_walls: wall_standing ("), std::string::npos)
      << walls.output;
  // --translation-grid G (session 38): the grid evaluated at G x G cells, its weights carried
  // over and its cell centres recomputed; the copy samples. From the shipped file (G 64 since
  // session 39) to 48, then that copy back to 64.
  CliRun coarse, fine;
  ASSERT_NO_FATAL_FAILURE(strip_checked("--translation-grid 48 " + model, "g48",
                                        {"\"translation_grid\": 48"}, &coarse));
  EXPECT_NE(coarse.output.find(" -> 48"), std::string::npos) << coarse.output;
  ASSERT_NO_FATAL_FAILURE(strip_checked("--translation-grid 64 " + path("g48.pt"), "g64",
                                        {"\"translation_grid\": 64"}, &fine));
  EXPECT_NE(fine.output.find("translation_grid: 48 -> 64"), std::string::npos) << fine.output;
  const struct {
    std::string args, message;
  } bad[] = {
      {"--translation-grid 500 " + model, "translation_grid must be 0 (off) or in [2, 128]"},
      {"--translation-grid 64 " + path("run/last.pt"), "has no translation grid"},
      {"--fit-footprint-quantile 0.5 " + model, "needs --data DIR"},
      {"--data " + path("d") + " " + model, "--data is only read by --fit-footprint-quantile"},
      {"--fit-footprint-quantile 1.5 --data " + path("d") + " " + model, "must be in [0, 1]"},
      {"--fit-footprint-quantile-z 0.05 --data " + path("d") + " " + model,
       "--fit-footprint-quantile-z needs --fit-footprint-quantile"},
      {"--fit-footprint-quantile 0.5 --data " + path("d") + " " + path("run/last.pt"),
       "has no class footprint fit term"},
      {"--fit-footprint-quantile 0.5 --data " + path("nowhere") + " " + model, "nowhere"},
      {"--fit-footprint-class wardrobe=0.5 --data " + path("d") + " " + model,
       "--fit-footprint-class needs --fit-footprint-quantile"},
      {"--fit-footprint-quantile 0.5 --fit-footprint-class wardrobe --data " + path("d") + " " +
           model,
       "expects NAME=Q or NAME=Q,QZ"},
      {"--fit-footprint-quantile 0.5 --fit-footprint-class wardrobe=0.5,x --data " + path("d") +
           " " + model,
       "got 'wardrobe=0.5,x'"},
      {"--fit-footprint-quantile 0.5 --fit-footprint-class wardrobe=0.5,0.2,0.1 --data " +
           path("d") + " " + model,
       "expects NAME=Q or NAME=Q,QZ"},
      {"--fit-footprint-quantile 0.5 --fit-footprint-class wardrobe=1.5 --data " + path("d") + " " +
           model,
       "expects NAME=Q or NAME=Q,QZ"},
      {"--fit-footprint-quantile 0.5 --fit-footprint-class piano=0.5 --data " + path("d") + " " +
           model,
       "'piano': no such class"},
      {"--fit-weight-scale 0 " + model, "--fit-weight-scale must be in (0, 1000)"},
      {"--fit-weight-scale nan " + model, "--fit-weight-scale must be in (0, 1000)"},
      {"--fit-weight-scale 2 " + path("run/last.pt"), "the model has no fit term"},
      {"--angle-fit-weight-scale -1 " + model, "--angle-fit-weight-scale must be in [0, 1000)"},
      {"--angle-fit maybe " + model, "--angle-fit expects on or off, got 'maybe'"},
      {"--angle-fit on " + path("run/last.pt"), "it needs occupancy: true"},
      {"--angle-fit-weight-scale 2 " + path("run/last.pt"), "the model has no yaw fit"},
      {"--angle-fit-overlap yes " + model, "--angle-fit-overlap expects on or off, got 'yes'"},
      {"--angle-fit-overlap on " + path("run/last.pt"), "the model has no yaw fit"},
      {"--angle-fit-overlap-weight-scale 2 " + path("yawrun/last.pt"), "has no overlap weight"},
      {"--angle-fit-overlap-weight-scale -1 " + model, "must be in (0, 1000)"},
      {"--angle-fit-walls beds " + model, "angle_fit_walls must be 'all' or 'wall_standing'"},
      {"--angle-fit-walls all " + path("run/last.pt"), "the model has no yaw fit"},
      {"--fit-footprint-quantile 0.5 --fit-footprint-class bed=0.5 --fit-footprint-class bed=0.2 "
       "--data " +
           path("d") + " " + model,
       "class 'bed' given twice"},
  };
  for (const auto& c : bad) {
    const CliRun r = cofs("strip " + c.args + " -o " + path("x.pt"));
    EXPECT_EQ(r.rc, 2) << c.args << "\n" << r.output;
    EXPECT_NE(r.output.find(c.message), std::string::npos) << c.args << "\n" << r.output;
    EXPECT_FALSE(fs::exists(path("x.pt"))) << c.args;
  }
}

}  // namespace
