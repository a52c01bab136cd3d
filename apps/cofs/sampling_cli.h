// Options and plumbing shared by the commands that run a trained model (generate,
// complete, query, outliers, score): which checkpoint (default: the shipped
// models/<room_type>.pt), device, seed, temperature, refresh mode, and writing the
// resulting layouts as scene JSON + PNG (+ GLB).
#pragma once

#include <CLI/CLI.hpp>

#include <memory>
#include <string>
#include <vector>

#include "core/file_io.h"
#include "furniture_cli.h"
#include "layout/layout.h"
#include "sample/sampler.h"
#include "sample/session.h"

namespace cofs::cli {

struct ModelArgs {
  std::string model;      // checkpoint path; empty = shipped model of room_type
  std::string room_type;  // picks the shipped model
  std::string device = "cpu";
};

// The plausibility guard's switches, shared by the sampling commands and evaluate.
struct GuardArgs {
  bool no_orientation_guard = false;   // the guard checks collisions and the floor only
  bool no_rules_guard = false;         // ... nor the rules checker's overlap / floor tests
  bool no_relations_guard = false;     // ... nor its wall / chair / nightstand relations
  bool no_key_piece = false;           // the first object's class is not made a key piece
  bool no_heights_guard = false;       // ... nor floating objects and lamp heights
  bool exact_retries = false;          // the guard's retries at --refresh token, every token
  bool keep_unresolved = false;        // keep objects still implausible after the retries
  std::string guard_chairs = "model";  // the chair-at-table test: model (its checkpoint), on, off
  double snap_yaw_deg = kDefaultSnapYawDeg;  // a yaw this close to the walls is put on them

  // Sets the switches on `c` (InputError for a bad --guard-chairs).
  void apply(SamplingConfig& c) const;
};

struct SamplingArgs {
  uint64_t seed = 1;
  double temperature = 1.0;
  std::string refresh = "token";
  int max_retries =
      kDefaultGuardRetries;  // the plausibility guard, on by default; 0 = the paper's raw sampler
  GuardArgs guard;
};

struct OutputArgs {
  std::string out;          // folder
  bool glb = false;         // also implied by furniture.future
  FurnitureArgs furniture;  // --future options, where the command adds them
  bool no_png = false;
  int png_size = 768;
};

void add_model_options(CLI::App& app, ModelArgs& a);
void add_sampling_options(CLI::App& app, SamplingArgs& a);  // includes add_guard_options
void add_guard_options(CLI::App& app, GuardArgs& a);
void add_output_options(CLI::App& app, OutputArgs& a, bool required);

// Loads the checkpoint named by the args: --model, else the shipped model of --room-type
// (sample/session.h: shipped_model_path, open_model_session). InputError naming the path
// when missing or of another room type.
std::unique_ptr<ModelSession> open_model(const ModelArgs& a);

SamplingConfig sampling_config(const SamplingArgs& a);

// A floor plan for a request: from --floorplan (scene JSON, ATISS room folder or
// boxes.npz), else a procedural floor of the room type (seeded).
FloorPlan floor_for(const std::string& floorplan_path, const std::string& room_type, uint64_t seed);

// Checks the output options before any model work (--png-size in range, --out a folder
// that can be written: InputError naming the option) and opens the batch the layouts
// are staged in.
std::unique_ptr<FileBatch> open_output(const OutputArgs& a);

// Writes <stem>.json, .png (and .glb) of every layout into `batch`; batch.commit() then
// moves them into --out (all the files or, on any failure, none). Returns the JSON
// paths they will have. With `furniture` (open_furniture(a.furniture)), the GLBs draw
// 3D-FUTURE models and one line logs how many. `indices` (optional, one per layout): the
// numbers in the file names (<stem>_<index>), e.g. a shard's request indices; without
// them the layouts are numbered from 0, and a single layout is just <stem>.
std::vector<std::string> write_layouts(const std::vector<Layout>& layouts, const OutputArgs& a,
                                       const std::string& stem, FileBatch& batch,
                                       FurnitureCatalog* furniture = nullptr,
                                       const std::vector<int64_t>* indices = nullptr);

}  // namespace cofs::cli
