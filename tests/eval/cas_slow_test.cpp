// The CAS classifier can learn (the premise of the CAS sanity check in `cofs evaluate`):
// with the CPU settings it tells synthetic ground-truth bedrooms from the same rooms with
// their objects' positions shuffled, well above chance. Renders as `cofs evaluate` makes
// them (fid_render_options), the protocol's split sizes.
#include <gtest/gtest.h>

#include <iostream>

#include "eval/cas.h"
#include "layout/room_type.h"
#include "render/render.h"
#include "synth/synth.h"

namespace cofs {
namespace {

std::vector<Image> render_all(const std::vector<Layout>& rooms) {
  std::vector<Image> out;
  for (const auto& l : rooms) out.push_back(render_image(l, fid_render_options()));
  return out;
}

TEST(CasSlow, SeparatesGroundTruthFromShuffledPositions) {
  const RoomType& rt = room_type("bedroom");
  // As `cofs evaluate --max-rooms 120`: 60 real train rooms, 120 test rooms whose
  // shuffled copies stand in for the generated ones (60 to train, 60 to test).
  const auto real_train = render_all(synth_rooms(rt, 11, 60));
  const auto test_rooms = synth_rooms(rt, 12, 120);
  const auto real_test = render_all(test_rooms);
  const auto shuffled = render_all(cas_shuffle_positions(test_rooms, 3));
  CasOptions o = cas_cpu_options();
  o.repeats = 1;
  o.quiet = true;
  const CasResult r = classification_accuracy(real_train, real_test, shuffled, o);
  std::cout << "accuracy " << r.accuracy.mean << ", last-epoch BCE " << r.last_epoch_loss << ", "
            << r.seconds << " s\n";
  EXPECT_EQ(r.train_per_class, 60);
  EXPECT_EQ(r.test_per_class, 60);
  EXPECT_GE(r.accuracy.mean, 0.75) << "last-epoch BCE " << r.last_epoch_loss;
  EXPECT_LT(r.last_epoch_loss, 0.5);
}

}  // namespace
}  // namespace cofs
