// attention_scores / attention_values (the packed-kernel products of attention_core)
// against torch: operands as the encoder passes them (views into one fused q/k/v
// projection, rows 3 D apart) and as the decoder cache holds them (rows inside a larger
// capacity), key counts that are not a multiple of the panel width, and one head per
// batch row or several. Also PackedWeight::pack_strided against pack on a transposed copy.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>

#include "model/attention_rows.h"
#include "model/packed_linear.h"

namespace cofs {
namespace {

HeadStrides strides(const torch::Tensor& t) {
  return {t.stride(0), t.stride(1), t.stride(2)};
}

// softmax(q k^T / sqrt(dh)) v with heads merged, (B, Tq, H dh), through the two raw products.
torch::Tensor raw_attention(const torch::Tensor& q, const torch::Tensor& k,
                            const torch::Tensor& v) {
  const int64_t b = q.size(0), h = q.size(1), tq = q.size(2), tk = k.size(2), dh = q.size(3);
  auto scores = torch::empty({b, h, tq, tk});
  attention_scores(q.data_ptr<float>(), strides(q), k.data_ptr<float>(), strides(k), b, h, tq, tk,
                   dh, scores.data_ptr<float>());
  auto expect = torch::matmul(q, k.transpose(2, 3)) / std::sqrt(static_cast<double>(dh));
  EXPECT_TRUE(torch::allclose(scores, expect, 1e-5, 1e-5))
      << (scores - expect).abs().max().item<float>();
  auto p = torch::softmax(scores, -1).contiguous();
  auto out = torch::empty({b, tq, h * dh});
  attention_values(p.data_ptr<float>(), v.data_ptr<float>(), strides(v), b, h, tq, tk, dh,
                   out.data_ptr<float>(), h * dh);
  return out;
}

torch::Tensor reference(const torch::Tensor& q, const torch::Tensor& k, const torch::Tensor& v) {
  const int64_t b = q.size(0), tq = q.size(2), dh = q.size(3);
  auto p =
      torch::softmax(torch::matmul(q, k.transpose(2, 3)) / std::sqrt(static_cast<double>(dh)), -1);
  return torch::matmul(p, v).transpose(1, 2).reshape({b, tq, q.size(1) * dh});
}

TEST(AttentionRows, MatchesTorchOnViewsOfAFusedProjection) {
  torch::manual_seed(5);
  for (auto [b, h, t, dh] :
       {std::array<int64_t, 4>{1, 4, 65, 64}, std::array<int64_t, 4>{2, 3, 13, 8},
        std::array<int64_t, 4>{3, 1, 1, 16}}) {
    auto qkv = torch::randn({b, t, 3 * h * dh}).view({b, t, 3, h, dh}).permute({2, 0, 3, 1, 4});
    auto q = qkv[0], k = qkv[1], v = qkv[2];  // (B, H, T, dh), rows 3 H dh apart
    auto got = raw_attention(q, k, v);
    auto want = reference(q, k, v);
    EXPECT_TRUE(torch::allclose(got, want, 1e-5, 1e-5))
        << "b " << b << " h " << h << " t " << t << ": " << (got - want).abs().max().item<float>();
  }
}

TEST(AttentionRows, MatchesTorchOnACacheWithSpareCapacityAndFewerQueries) {
  torch::manual_seed(6);
  const int64_t b = 2, h = 4, dh = 32, tk = 37, cap = 80, tq = 5;
  auto store = torch::randn({2, b, h, cap, dh});
  auto k = store[0].narrow(2, 0, tk), v = store[1].narrow(2, 0, tk);  // (B, H, Tk, dh)
  auto q = torch::randn({b, tq, h, dh}).transpose(1, 2);              // (B, H, Tq, dh)
  auto got = raw_attention(q, k, v);
  auto want = reference(q, k, v);
  EXPECT_TRUE(torch::allclose(got, want, 1e-5, 1e-5)) << (got - want).abs().max().item<float>();
}

TEST(AttentionRows, PackStridedEqualsPackOfTheTransposedCopy) {
  torch::manual_seed(7);
  auto a = torch::randn({19, 23});  // read as W = a^T (23, 19) through strides
  auto at = a.t().contiguous();
  PackedWeight strided, plain;
  strided.pack_strided(a.data_ptr<float>(), nullptr, 23, 19, 1, 23);
  plain.pack(at.data_ptr<float>(), nullptr, 23, 19);
  EXPECT_EQ(strided.panels, plain.panels);
  strided.pack_strided(a.data_ptr<float>(), nullptr, 19, 23, 23, 1);  // W = a, reusing storage
  plain.pack(a.data_ptr<float>(), nullptr, 19, 23);
  EXPECT_EQ(strided.panels, plain.panels);
  EXPECT_EQ(strided.bias, plain.bias);
}

}  // namespace
}  // namespace cofs
