// Behaviour tests of a trained model, beyond its loss (issue 8): does it copy a layout it
// is shown, and does its output change when its input does.
//
//   copy_test          every token of each room visible in the condition C; the
//                      teacher-forced network must give the true class as its argmax and
//                      put each continuous token's most probable component within a few
//                      bins of the truth. A model whose yaw head ignores its input fails
//                      it (the collapse of issue 8: four equal spikes, yaw copied 25-50%).
//   yaw_distribution   the 256-bin yaw distribution of one object placed first in the
//                      sequence, C all MASK, its class, position and size given: compare
//                      two inputs by total variation (0 = the input did not matter).
//   floor_dependence   the same for the first object's position under two floor plans.
//   key_piece_respect  the room's key piece (bed, sofa, dining table) fixed at its true
//                      pose, the other objects drawn: how often one of them lands on it
//                      (ground truth: never), next to how often one lands on the piece's
//                      mirror image, where nothing stands (a model that placed objects
//                      without looking at the piece would hit both about as often).
//   collision_flagging the room's smallest floor object moved onto the centre of its
//                      largest one, and onto that centre's mirror image about the floor's
//                      centre (the same distances to the walls of a rectangular room),
//                      where nothing stands: how often the model finds the moved object
//                      less likely on the largest object than at the mirror spot (its
//                      outlier score, given the rest of the room). Training rooms never
//                      overlap, so a model that learnt that would say so nearly always;
//                      one blind to overlaps is left with the other cues (a nightstand
//                      belongs near the bed, so on it can even look better).
//   relation_placement one object that meets a relation of the rules checker taken out
//                      of the room, every other object fixed, and drawn again with only its
//                      class given (the last object of the sequence): how often it meets the
//                      relation again (ground truth: always). Chairs: a dining, plain or
//                      dressing chair at a table (chair_at); nightstands: beside a bed's head
//                      (nightstand_beside); TV stands: faced by a sofa or bed (seat_faces_tv).
//                      This is what every retry of the guard's relation tests asks of a
//                      model: the chair test helped the dining model (66% of chairs redrawn
//                      at a table) and harmed the living one (18%; session 22).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "layout/layout.h"
#include "model/checkpoint.h"
#include "sample/sampler.h"

namespace cofs {

struct CopyStats {
  int64_t objects = 0;
  int64_t class_correct = 0;
  std::array<int64_t, 7> within{};  // per attribute (tx .. yaw): mode within tolerance
  double class_rate() const;
  double value_rate(int attr) const;  // attr in 0..6
  double min_value_rate() const;      // the worst attribute
};

// Rooms in stored order, unrotated; `tolerance_bins` in bins of the 256-bin grid.
CopyStats copy_test(LoadedModel& lm, const std::vector<Layout>& rooms, double tolerance_bins,
                    const torch::Device& device);

// (256) probabilities over the bins of attribute `attr` (0..6: tx, ty, tz, sx, sy, sz,
// yaw) of room.objects[object], placed first in the sequence with C all MASK, its
// earlier tokens given (teacher forcing).
std::vector<double> value_distribution(LoadedModel& lm, const Layout& room, int object, int attr,
                                       const torch::Device& device);
// value_distribution of the yaw (see above).
std::vector<double> yaw_distribution(LoadedModel& lm, const Layout& room, int object,
                                     const torch::Device& device);

// Mean total variation between the yaw distribution of each room's first wall-standing
// object (is_wall_standing) and that of the same object moved to the point-reflected
// position (-x, -z), i.e. to the opposite side of the room: 0 when the yaw ignores where
// the object stands. `n` (optional) gets the number of rooms that had such an object.
double yaw_dependence(LoadedModel& lm, const std::vector<Layout>& rooms,
                      const torch::Device& device, int64_t* n = nullptr);

// Mean total variation between the distributions of the first object's tx and tz (its
// class given, C all MASK: the floor plan is the only other input) on its own floor and
// on the next room's floor: 0 when the positions ignore the floor plan. Rooms whose
// first object hangs from the ceiling are skipped; `n` gets the number of pairs.
double floor_dependence(LoadedModel& lm, const std::vector<Layout>& rooms,
                        const torch::Device& device, int64_t* n = nullptr);

struct KeyPieceStats {
  int64_t rooms = 0;               // rooms with a key piece and at least one other floor object
  int64_t overlapping = 0;         // ... where a drawn floor object overlaps the fixed piece
  int64_t mirror_rooms = 0;        // ... whose key piece's mirror image lies on the floor
  int64_t overlapping_mirror = 0;  // ... of them where a drawn object overlaps that image
  double rate() const;
  double mirror_rate() const;
};

// For each room with a key piece (is_key_piece; its first one) inside the model's value
// range (a piece outside it cannot be fixed and is skipped), that piece fixed in the
// condition with all its attributes and the room's other objects (as many as it has)
// drawn by `cfg` on its floor (sample_in_chunks: 32 rooms per Sampler::sample call). A drawn
// floor object "overlaps" when its footprint shares more than cfg.collision_area with the
// piece's; the mirror image is the piece turned half round about the floor centre (-x,
// -z), counted only where it lies on the floor (outside_distance <= cfg.outside_margin).
KeyPieceStats key_piece_respect(LoadedModel& lm, const std::vector<Layout>& rooms,
                                const SamplingConfig& cfg, const torch::Device& device);

struct CollisionFlagStats {
  int64_t rooms = 0;     // rooms with both moves (see collision_flagging)
  int64_t lower_on = 0;  // ... where the object is less likely on the largest object
  double mean_gap = 0;   // mean log-likelihood at the mirror spot minus on the object (nats)
  double rate() const;   // lower_on / rooms
};

// For each room (at most the model's max_objects objects, 3 or more floor objects): its
// largest floor object by footprint and its smallest other floor object, moved (x and z;
// its size and yaw kept) onto the largest's centre, where it must overlap it by more than
// `collision_area`, and onto the mirror image of that centre (-x, -z), where it must lie
// on the floor (outside_distance <= outside_margin) and overlap no object by more than
// `collision_area`; rooms without both are skipped. Each moved layout is scored by
// Sampler::object_scores (the moved object given the rest).
CollisionFlagStats collision_flagging(LoadedModel& lm, const std::vector<Layout>& rooms,
                                      double collision_area, double outside_margin,
                                      const torch::Device& device);

// The relations relation_placement redraws an object for.
enum class Placement { kChairAtTable, kNightstandByBed, kTvFacedBySeat };
inline constexpr Placement kPlacements[] = {Placement::kChairAtTable, Placement::kNightstandByBed,
                                            Placement::kTvFacedBySeat};
// "chair_at_table", "nightstand_near_bed", "sofa_faces_tv" (the rules checker's names).
const char* placement_name(Placement p);

struct PlacementStats {
  int64_t rooms = 0;      // rooms with an object meeting the relation (see relation_placement)
  int64_t met = 0;        // ... where the redrawn object meets it again
  int64_t colliding = 0;  // ... where it overlaps another floor object (> collision_area)
  double rate() const;    // met / rooms
  double colliding_rate() const;
};

// For each room (at most the model's max_objects objects, all inside the model's value
// range): its first object that meets relation `p` (a dining, plain or dressing chair at
// a table; a nightstand beside a bed; a TV stand faced by a sofa or bed), moved to the end
// of the sequence with only its class fixed, the other objects fixed with all their
// attributes, and drawn by `cfg` (sample_in_chunks).
PlacementStats relation_placement(LoadedModel& lm, const std::vector<Layout>& rooms, Placement p,
                                  const SamplingConfig& cfg, const torch::Device& device);

// 0.5 * sum |p - q|.
double total_variation(const std::vector<double>& p, const std::vector<double>& q);

}  // namespace cofs
