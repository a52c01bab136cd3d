// The spatial translation head (model/translation_grid.h): its config, that its tx and tz
// are proper mixtures with one component per cell (the other heads padded without
// mass), that a cell's weight reads the occupancy raster at that cell in the right frame
// (an object's footprint makes exactly its cells unlikely for tz at its column), that tz
// reads the column at tx, and that the loss reaches the CNN through it. The footprint fit
// (cfg.translation_fit): its config, its geometry (inside, outside, turned by the yaw)
// and that it moves tx's column weights.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>

#include "core/error.h"
#include "layout/layout.h"
#include "model/cofs_model.h"
#include "model/mixture.h"
#include "model/occupancy.h"
#include "model/translation_grid.h"
#include "model_fixtures.h"
#include "test_util.h"

namespace cofs {
namespace {

constexpr int kGrid = 16;

ModelConfig grid_config() {
  ModelConfig c = test::tiny_model_config();
  c.mask_size = 64;
  c.occupancy = true;
  // tx, tz in [-3, 3] m, the mask window +-3 m: the grid's cells are the mask's 4 x 4 blocks.
  c.occupancy_frame = {-3, 3, -3, 3, 0.1, 1.5, 0.1, 1.5, -M_PI, M_PI, 3.0};
  c.translation_grid = kGrid;
  return c;
}

TEST(TranslationGrid, ConfigNeedsOccupancyAndRoundTrips) {
  ModelConfig c = grid_config();
  c.validate();
  EXPECT_EQ(c.mixture_components(), std::max(kGrid, c.n_mixtures));
  const ModelConfig back = ModelConfig::from_json(c.to_json(), "x");
  EXPECT_EQ(back.translation_grid, kGrid);
  ModelConfig plain;
  EXPECT_EQ(plain.translation_grid, 0);  // the paper's head by default
  EXPECT_EQ(plain.mixture_components(), plain.n_mixtures);
  c.occupancy = false;
  c.occupancy_frame.clear();
  test::expect_input_error([&] { c.validate(); }, "occupancy");  // a grid without occupancy
  c = grid_config();
  c.translation_grid = 1;
  EXPECT_THROW(c.validate(), InputError);
  c.set("translation_grid", "8");
  EXPECT_EQ(c.translation_grid, 8);
}

TEST(TranslationGrid, PadsTheOtherHeadsWithoutMass) {
  torch::manual_seed(1);
  auto p = torch::randn({2, 3, 12});  // 4 components
  auto q = pad_mixture(p, 9);         // (2, 3, 27)
  ASSERT_EQ(q.size(-1), 27);
  auto x = torch::rand({2, 3}) * 2 - 1;
  EXPECT_TRUE(torch::allclose(mixture_nll(p, x), mixture_nll(q, x), 1e-5, 1e-6));
  EXPECT_TRUE(torch::allclose(mixture_bin_probs(p), mixture_bin_probs(q), 1e-6, 1e-7));
  EXPECT_TRUE(torch::equal(pad_mixture(p, 4), p));
}

// tx and tz: G components, one per cell (means inside their cells), proper distributions;
// the other attributes are their MLP heads' mixtures, padded.
TEST(TranslationGrid, TxAndTzAreMixturesOverTheCells) {
  torch::NoGradGuard no_grad;
  torch::manual_seed(2);
  const ModelConfig c = grid_config();
  CofsModel m(c);
  m->eval();
  ModelInput in = test::random_model_input(c, 2, 3);
  const ModelOutput out = m->forward(in);
  const int64_t mc = c.mixture_components();
  ASSERT_EQ(out.mix_params.sizes(), torch::IntArrayRef({2, 3, 7, 3 * mc}));
  const double w = 2.0 / kGrid;
  for (int attr : {kTx, kTz}) {
    auto p = out.mix_params.select(2, attr);  // (B, K, 3M)
    auto means = p.narrow(-1, mc, kGrid);     // (B, K, G)
    auto centres = torch::linspace(-1 + w / 2, 1 - w / 2, kGrid);
    EXPECT_LE((means - centres).abs().max().item<double>(), w / 2 + 1e-6) << attr;
    EXPECT_LE(p.narrow(-1, 2 * mc, kGrid).max().item<double>(), std::log(w) + 1e-6) << attr;
    auto probs = mixture_bin_probs(p);  // (B, K, 256)
    EXPECT_TRUE(torch::allclose(probs.sum(-1), torch::ones({2, 3}), 1e-4, 1e-4)) << attr;
  }
  // ty comes from the MLP head (attributes 0..2 share it in the paper), padded.
  auto h = torch::randn({4, c.d_model});
  EXPECT_TRUE(
      torch::allclose(m->mixture_params(h, kTy), pad_mixture(m->translation_head->forward(h), mc)));
  EXPECT_THROW(m->mixture_params(h, kTx), c10::Error);  // the grid needs the object's cells
}

// The frame: object 0's footprint, a 1.5 x 1.5 m square at x = 1.5, z = -1.5, covers
// columns 10..13 and rows 2..5 of the 16 x 16 grid (cells of 0.375 m over [-3, 3]); with
// the cells reading only the raster's channel of the objects before (weights set by hand),
// object 1's tz given tx = 1.5 has almost no mass on rows 2..5 and the rest spread evenly.
TEST(TranslationGrid, AFootprintMakesItsCellsUnlikely) {
  torch::NoGradGuard no_grad;
  const ModelConfig c = grid_config();
  CofsModel m(c);
  m->eval();
  auto& g = *m->translation_grid;
  for (auto& p : g.parameters()) p.zero_();
  g.proj0->weight[0][1][0][0] = 1.0;  // cell channel 0 = objects before, at the cell
  g.mix->weight[0][0][0][0] = 1.0;
  g.query_z->bias[0] = -30.0;  // logit = -30 x occupied
  ModelInput in = test::random_model_input(c, 1, 2);
  in.n_objects.fill_(2);
  in.cond_masked.fill_(true);
  in.floor.fill_(1.0);
  auto v = in.seq_val.select(1, 0).select(0, 0);  // object 0 (7)
  v[kTx] = 0.5;                                   // 1.5 m
  v[kTz] = -0.5;                                  // -1.5 m
  v[kSx] = (0.75 - 0.1) / 1.4 * 2 - 1;            // half-size 0.75 m
  v[kSz] = (0.75 - 0.1) / 1.4 * 2 - 1;
  v[kYaw] = 0.0;
  auto pass = m->occupancy_pass(in.seq_val, m->occupancy_scene(in), 1, 1);
  auto cells = pass.cells.select(1, 0);                       // (1, C_L, G, G)
  EXPECT_NEAR(cells[0][0][5][11].item<double>(), 1.0, 1e-5);  // rows z, columns x
  EXPECT_NEAR(cells[0][0][8][11].item<double>(), 0.0, 1e-5);
  EXPECT_NEAR(cells[0][0][5][4].item<double>(), 0.0, 1e-5);
  EXPECT_NEAR(cells.select(1, 0).sum().item<double>(), 16.0, 1e-4);  // 4 x 4 cells
  auto h = torch::zeros({1, c.d_model});
  auto tz = m->mixture_params(h, kTz, cells, torch::tensor({0.5f}));  // (1, 3M)
  auto logits = tz.narrow(-1, 0, kGrid).squeeze(0);
  for (int r = 0; r < kGrid; ++r) {
    const bool covered = r >= 2 && r <= 5;
    EXPECT_NEAR(logits[r].item<double>(), covered ? -30.0 : 0.0, 1e-4) << "row " << r;
  }
  // Elsewhere along x the column is free: every row equally likely.
  auto free_col = m->mixture_params(h, kTz, cells, torch::tensor({-0.5f}));
  EXPECT_LT(free_col.narrow(-1, 0, kGrid).abs().max().item<double>(), 1e-4);
  // tx: a column is as likely as its free rows (logsumexp): columns 10..13 lose 4 of 16.
  g.query_x->bias[0] = -30.0;
  auto tx = m->mixture_params(h, kTx, cells).narrow(-1, 0, kGrid).squeeze(0);
  EXPECT_NEAR(tx[11].item<double>() - tx[4].item<double>(), std::log(12.0 / 16.0), 1e-4);
}

// tz reads tx through the column it picks: at a cell's centre exactly that column's
// features, between two centres the linear blend.
TEST(TranslationGrid, TzReadsTheColumnAtTx) {
  torch::NoGradGuard no_grad;
  torch::manual_seed(5);
  const ModelConfig c = grid_config();
  CofsModel m(c);
  auto& g = *m->translation_grid;
  auto cells = torch::randn({1, TranslationGridImpl::kChannels, kGrid, kGrid});
  auto h = torch::randn({1, c.d_model});
  const double w = 2.0 / kGrid;
  auto at = [&](double x) { return m->mixture_params(h, kTz, cells, torch::tensor({float(x)})); };
  // The logits for column 5 by hand: query_z's first C_L + C_P outputs against the
  // column's features and the positional features of (x, z_r).
  const double x5 = -1 + 5.5 * w;
  auto q = g.query_z->forward(h).view({3, -1});  // (3, C)
  auto col = cells[0].select(2, 5);              // (C_L, G)
  std::vector<torch::Tensor> pe;
  for (int f = 0; f < TranslationGridImpl::kFrequencies; ++f)
    pe.push_back(torch::full({kGrid}, std::sin(M_PI * 0.5 * std::pow(2.0, f) * x5)));
  for (int f = 0; f < TranslationGridImpl::kFrequencies; ++f)
    pe.push_back(torch::full({kGrid}, std::cos(M_PI * 0.5 * std::pow(2.0, f) * x5)));
  auto z = g.centres;
  for (int f = 0; f < TranslationGridImpl::kFrequencies; ++f)
    pe.push_back(torch::sin(M_PI * 0.5 * std::pow(2.0, f) * z));
  for (int f = 0; f < TranslationGridImpl::kFrequencies; ++f)
    pe.push_back(torch::cos(M_PI * 0.5 * std::pow(2.0, f) * z));
  pe.push_back(torch::ones({kGrid}));
  auto features = torch::cat({col, torch::stack(pe, 0)}, 0);  // (C, G)
  auto expect = torch::matmul(q[0], features);                // (G)
  EXPECT_TRUE(torch::allclose(at(x5).narrow(-1, 0, kGrid).squeeze(0), expect, 1e-4, 1e-4));
  // Halfway between columns 5 and 6, the learnt part is the mean of the two columns'.
  // Logits: the learnt part only (positional weights and their biases zero).
  g.query_z->weight.narrow(0, TranslationGridImpl::kChannels, TranslationGridImpl::kPositional)
      .zero_();
  g.query_z->bias.narrow(0, TranslationGridImpl::kChannels, TranslationGridImpl::kPositional)
      .zero_();
  auto learnt = [&](double x) { return at(x).narrow(-1, 0, kGrid).squeeze(0); };
  EXPECT_TRUE(torch::allclose(learnt(x5 + w / 2), 0.5 * (learnt(x5) + learnt(x5 + w)), 1e-4, 1e-4));
}

// The loss reaches the occupancy CNN and the grid's parameters through tx and tz.
TEST(TranslationGrid, TrainsThroughTheCells) {
  torch::manual_seed(6);
  const ModelConfig c = grid_config();
  CofsModel m(c);
  m->train();
  ModelInput in = test::random_model_input(c, 2, 3);
  auto nll = m->token_nll(m->forward(in), in);
  nll.cont.select(-1, kTz).sum().backward();
  EXPECT_GT(m->translation_grid->query_z->weight.grad().abs().sum().item<double>(), 0.0);
  EXPECT_GT(m->translation_grid->proj1->weight.grad().abs().sum().item<double>(), 0.0);
  EXPECT_GT(m->occupancy->conv1->weight.grad().abs().sum().item<double>(), 0.0);
  EXPECT_TRUE(torch::isfinite(nll.sum()).item<bool>());
}

// ---- footprint fit ----------------------------------------------------------------------

TEST(TranslationGrid, FitNeedsTheGridAndSizesBeforeTranslation) {
  ModelConfig c = grid_config();
  c.translation_fit = true;  // in the paper's order: translation before size
  test::expect_input_error([&] { c.validate(); }, "attribute_order");
  c.attribute_order = "size,angle,translation";
  c.validate();
  EXPECT_TRUE(ModelConfig::from_json(c.to_json(), "x").translation_fit);
  c.translation_grid = 0;
  EXPECT_THROW(c.validate(), InputError);
  EXPECT_FALSE(ModelConfig().translation_fit);  // off by default
}

// Normalised values of one object (the frame of grid_config) with half sizes hx, hz (m)
// and yaw (rad).
torch::Tensor object_values(double hx, double hz, double yaw) {
  auto v = torch::zeros({1, kNumAttrs});
  v[0][kSx] = (hx - 0.1) / 0.7 - 1.0;
  v[0][kSz] = (hz - 0.1) / 0.7 - 1.0;
  v[0][kYaw] = yaw / M_PI;
  return v;
}

// Free floor x in [-2, 2], z in [-1, 1] on the 64 x 64 mask of the +-3 m window.
torch::Tensor free_floor(const ModelConfig& c) {
  const int64_t m = c.mask_size;
  auto centres = torch::arange(m).to(torch::kFloat).add(0.5).mul(6.0 / m).sub(3.0);  // (m)
  auto x = centres.view({1, m}).abs() <= 2.0, z = centres.view({m, 1}).abs() <= 1.0;
  return (x & z).to(torch::kFloat).view({1, 1, m, m});
}

TEST(TranslationGrid, FitIsOneInsideZeroOutsideAndTurnsWithTheYaw) {
  ModelConfig c = grid_config();
  const auto free = free_floor(c);
  // Cell centres (16 cells over +-3 m): x_i = -3 + (2 i + 1) 3 / 16; cell 8 at 0.1875 m,
  // cell 15 at 2.8125 m, row 11 at 1.3125 m... row 10 at 0.9375 m, row 9 at 0.5625 m.
  auto at = [](const torch::Tensor& f, int r, int i) { return f[0][0][r][i].item<double>(); };
  const auto small = footprint_fit(free, object_values(0.5, 0.25, 0.0), kGrid, c);
  EXPECT_EQ(small.sizes(), (std::vector<int64_t>{1, 1, kGrid, kGrid}));
  EXPECT_GT(at(small, 8, 8), std::log(0.99)) << "a small object in the middle of the floor";
  EXPECT_LT(at(small, 8, 15), std::log(0.01)) << "its centre 0.8 m beyond the wall";
  EXPECT_LT(at(small, 12, 8), std::log(0.01)) << "beyond the z wall";
  // A long object (2 m along its local x, 0.2 m deep) at z = 0.5625 m, 0.44 m from the z
  // wall: fits lying along x, does not fit turned a quarter (then 1 m of it either side).
  const auto along = footprint_fit(free, object_values(1.0, 0.1, 0.0), kGrid, c);
  const auto across = footprint_fit(free, object_values(1.0, 0.1, M_PI / 2), kGrid, c);
  EXPECT_GT(at(along, 9, 8), std::log(0.99));
  EXPECT_LT(at(across, 9, 8), std::log(0.85));
  EXPECT_GT(at(across, 9, 8), std::log(0.4));
  // Turned a quarter it fits in the middle row again, and the x wall matters less: at
  // x = 1.6875 m (cell 12) lying along x it sticks out, across it fits.
  EXPECT_GT(at(across, 8, 8), std::log(0.99));
  EXPECT_LT(at(along, 8, 12), std::log(0.9));
  EXPECT_GT(at(across, 8, 12), std::log(0.99));
}

// With the fit and every learnt logit zero, tx's column weights are the log of the summed
// fit over each column's cells: columns where the object cannot stand get no mass.
TEST(TranslationGrid, FitMovesTxsColumnWeights) {
  ModelConfig c = grid_config();
  c.attribute_order = "size,angle,translation";
  c.translation_fit = true;
  torch::NoGradGuard no_grad;
  TranslationGrid grid(c);
  grid->query_x->weight.zero_();
  grid->query_x->bias.zero_();
  const auto log_fit = footprint_fit(free_floor(c), object_values(0.5, 0.25, 0.0), kGrid, c);
  auto cells =
      torch::cat({torch::randn({1, TranslationGridImpl::kChannels, kGrid, kGrid}), log_fit}, 1);
  const auto p = grid->tx_params(torch::randn({1, c.d_model}), cells);  // (1, 3G)
  const auto weights = p.narrow(1, 0, kGrid)[0];
  const auto want = torch::logsumexp(log_fit[0][0], 0);  // over the rows of each column
  EXPECT_LT((weights - want).abs().max().item<double>(), 1e-5);
  EXPECT_GT(weights[8].item<double>() - weights[15].item<double>(), 5.0);
  EXPECT_THROW(grid->tx_params(torch::randn({1, c.d_model}),
                               cells.narrow(1, 0, TranslationGridImpl::kChannels)),
               c10::Error);  // the fit channel is required
}

// ---- the class footprint (translation_fit_footprint "class") --------------------------

TEST(TranslationGrid, ClassFootprintFitKeepsThePapersOrder) {
  ModelConfig c = grid_config();
  c.translation_fit = true;
  c.translation_fit_footprint = "class";  // in the paper's order: translation before size
  test::expect_input_error([&] { c.validate(); }, "class_footprints");
  c.class_footprints.assign(2 * static_cast<size_t>(c.n_classes), 0.4);
  c.validate();
  const ModelConfig back = ModelConfig::from_json(c.to_json(), "x");
  EXPECT_EQ(back.translation_fit_footprint, "class");
  EXPECT_EQ(back.class_footprints, c.class_footprints);
  c.class_footprints[1] = std::nan("");
  test::expect_input_error([&] { c.validate(); }, "class_footprints[1]");
  c.class_footprints[1] = 0.4;
  c.class_overhead = {1};  // one per class or none
  test::expect_input_error([&] { c.validate(); }, "class_overhead");
  c.class_overhead.assign(static_cast<size_t>(c.n_classes), 0);
  c.class_overhead[0] = 2;
  test::expect_input_error([&] { c.validate(); }, "class_overhead[0]");
  c.class_overhead[0] = 1;
  c.validate();
  EXPECT_EQ(ModelConfig::from_json(c.to_json(), "x").class_overhead, c.class_overhead);
  c.translation_fit_footprint = "drawn";
  test::expect_input_error([&] { c.validate(); }, "translation_fit_footprint");
  EXPECT_EQ(ModelConfig().translation_fit_footprint, "own");  // the session-15 fit by default
}

// The class footprint's term has a weight per decoder state, fit_scale exp(fit_gate(h)):
// 1 at the start (the gate is zero, so --init-from starts from fit_scale), then whatever a
// class's state makes it; the own footprint keeps the one scalar.
TEST(TranslationGrid, ClassFitWeightIsGatedByTheDecoderState) {
  ModelConfig c = grid_config();
  c.translation_fit = true;
  c.translation_fit_footprint = "class";
  c.class_footprints.assign(2 * static_cast<size_t>(c.n_classes), 0.3);
  torch::NoGradGuard no_grad;
  TranslationGrid grid(c);
  ASSERT_TRUE(grid->fit_gate);
  const auto h = torch::randn({3, c.d_model});
  EXPECT_LT((grid->fit_weight(h) - 1.0).abs().max().item<double>(), 1e-6);
  grid->fit_gate->bias.fill_(std::log(3.0));
  grid->fit_gate->weight.zero_();
  grid->fit_gate->weight[0][0] = 1.0;
  const auto w = grid->fit_weight(h);
  EXPECT_LT((w - 3.0 * torch::exp(h.select(1, 0))).abs().max().item<double>(), 1e-4);
  // The weight multiplies the term in tx's logits: with every learnt logit zero, the
  // column weights are logsumexp over rows of w * term.
  grid->query_x->weight.zero_();
  grid->query_x->bias.zero_();
  const auto term = torch::rand({3, 1, kGrid, kGrid}) * -4.0;
  const auto cells =
      torch::cat({torch::randn({3, TranslationGridImpl::kChannels, kGrid, kGrid}), term}, 1);
  const auto p = grid->tx_params(h, cells);
  const auto want = torch::logsumexp(w.view({3, 1, 1}) * term.select(1, 0), 1);  // (3, G)
  EXPECT_LT((p.narrow(1, 0, kGrid) - want).abs().max().item<double>(), 1e-4);
  c.translation_fit_footprint = "own";
  c.attribute_order = "size,angle,translation";
  EXPECT_FALSE(TranslationGrid(c)->fit_gate);
}

// The overlap (m^2) of a box centred at (x, z) with half sizes (hx, hz) with the pixels of
// 1 - free (m x m over +-side; everything outside the window occupied), by 200 x 200 points.
double brute_overlap(const torch::Tensor& free, double side, double x, double z, double hx,
                     double hz) {
  const int64_t m = free.size(-1);
  const torch::Tensor flat = free.reshape({m, m}).contiguous();
  const auto f = flat.accessor<float, 2>();
  constexpr int kN = 200;
  double sum = 0.0;
  for (int a = 0; a < kN; ++a) {
    for (int b = 0; b < kN; ++b) {
      const double px = x + hx * (2.0 * (a + 0.5) / kN - 1.0);
      const double pz = z + hz * (2.0 * (b + 0.5) / kN - 1.0);
      const auto col = static_cast<int64_t>(std::floor((px + side) / (2.0 * side) * m));
      const auto row = static_cast<int64_t>(std::floor((pz + side) / (2.0 * side) * m));
      const bool out = col < 0 || col >= m || row < 0 || row >= m;
      sum += out ? 1.0 : 1.0 - f[row][col];
    }
  }
  return sum / (kN * kN) * 4.0 * hx * hz;
}

// A class 2 m long and 0.2 m deep and a 0.5 m square one on the free floor less a 0.5 m
// block: the term is minus the overlap (in 0.05 m^2) of the footprint, less half a pixel,
// at the better quarter turn, as a brute-force count of the raster gives it; classes
// outside [0, C) (the end token) are points, which cover nothing.
TEST(TranslationGrid, ClassFitIsTheOverlapOfTheBetterQuarterTurnOfTheClassFootprint) {
  ModelConfig c = grid_config();
  c.class_footprints.assign(2 * static_cast<size_t>(c.n_classes), 0.25);
  c.class_footprints[0] = 1.0;
  c.class_footprints[1] = 0.1;
  auto free = free_floor(c);
  // Occupied: x in [0.5625, 1.125], z in [-0.5625, 0] (pixels 38..43, rows 26..31).
  free.narrow(2, 26, 6).narrow(3, 38, 6).zero_();
  const int64_t k = c.n_classes;
  const auto fit = class_footprint_fit(torch::cat({free, free, free}, 0),
                                       torch::tensor({int64_t{0}, int64_t{1}, k}), kGrid, c);
  ASSERT_EQ(fit.sizes(), (std::vector<int64_t>{3, 1, kGrid, kGrid}));
  const double side = 3.0, half_pixel = 3.0 / 64.0;
  auto cell = [](int i) { return -3.0 + (2 * i + 1) * 3.0 / kGrid; };
  double worst = 0.0;
  for (int r = 0; r < kGrid; ++r) {
    for (int i = 0; i < kGrid; ++i) {
      const double x = cell(i), z = cell(r);
      const double hx = 1.0 - half_pixel, hz = 0.1 - half_pixel, sq = 0.25 - half_pixel;
      const double want0 = std::min(brute_overlap(free, side, x, z, hx, hz),
                                    brute_overlap(free, side, x, z, hz, hx));
      const double want1 = brute_overlap(free, side, x, z, sq, sq);
      worst = std::max(worst, std::abs(-fit[0][0][r][i].item<double>() * kFitOverlapUnit - want0));
      worst = std::max(worst, std::abs(-fit[1][0][r][i].item<double>() * kFitOverlapUnit - want1));
    }
  }
  EXPECT_LT(worst, 2e-3) << "m^2, against the brute-force overlap";
  auto at = [&](int o, int r, int i) { return fit[o][0][r][i].item<double>(); };
  EXPECT_GT(at(0, 9, 8), -0.01) << "near the z wall: lying along x, nothing covered";
  EXPECT_LT(at(0, 8, 15), -2.0) << "beyond the wall";
  EXPECT_LT(at(1, 7, 10), -2.0) << "the square on the occupied block";
  EXPECT_GT(at(1, 9, 10), -0.01) << "the square beside it";
  EXPECT_EQ(fit[2].abs().max().item<double>(), 0.0) << "a point covers nothing";
  EXPECT_THROW(class_footprint_fit(free, torch::tensor({int64_t{0}}), kGrid, grid_config()),
               c10::Error);  // no class footprints in the config
  // A ceiling class (class_overhead) has no term: a point.
  c.class_overhead.assign(static_cast<size_t>(k), 0);
  c.class_overhead[1] = 1;
  const auto lamp = class_footprint_fit(free, torch::tensor({int64_t{1}}), kGrid, c);
  EXPECT_EQ(lamp.abs().max().item<double>(), 0.0);
}

}  // namespace
}  // namespace cofs
