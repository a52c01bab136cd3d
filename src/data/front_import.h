// Import of raw 3D-FRONT + 3D-FUTURE into an ATISS-format dataset folder, without Python:
// what ATISS's scripts/preprocess_data.py writes (boxes.npz with every key, room_mask.png,
// dataset_stats.txt over train+val), plus splits.csv and import_summary.json.
//
// Per room type, the ATISS filters (front_categories.h) in ATISS's order: the room type
// (substring of the lower-cased 3D-FRONT type), more than one valid piece, every scale in
// [1e-5, 5], first room of each instance id (over every house, in file-name order), at
// least / at most N objects, every category mapped, not an invalid room, no blacklisted
// model, a bed (bedrooms), floor extent, split membership, furniture top <= 4 m and
// bottom >= -0.005 m; lamps optionally removed. What ATISS would crash on is a dropped
// room here: a malformed house (skipped whole), a malformed room, a model missing from
// model_info.json or from the 3D-FUTURE folder, a tilted piece, a room without floor.
// Every drop is counted by reason and listed (except rooms of other types) in
// <out>/import_summary.json.
//
// Resuming: a room folder whose boxes.npz exists is not rewritten (as ATISS does), and
// model bounds are cached in <out>/.import-cache/raw_model_bounds.tsv (keyed by model id,
// file size and mtime), never in the 3D-FUTURE folder; a re-run re-reads the house JSONs
// but no model it already measured. Houses and rooms are processed in parallel; the
// result does not depend on the number of jobs.
#pragma once

#include <cstddef>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace cofs {

struct FrontImportOptions {
  std::filesystem::path front_dir;      // 3D-FRONT: the house *.json files (not recursive)
  std::filesystem::path future_dir;     // 3D-FUTURE-model: <jid>/raw_model.obj
  std::filesystem::path model_info;     // empty: <future_dir>/model_info.json
  std::filesystem::path out;            // dataset folder (created; resumed if present)
  std::string room_type = "bedroom";    // bedroom, livingroom, diningroom, library
  std::filesystem::path splits;         // ATISS split CSV; empty: keep all, split by id hash
  std::filesystem::path invalid_rooms;  // instance ids to drop, one a line (optional)
  std::filesystem::path blacklist;      // model ids (jid) whose rooms are dropped (optional)
  bool without_lamps = false;           // remove ceiling and pendant lamps (ATISS option)
  int jobs = 0;                         // worker threads; 0 = all cores
  bool progress = true;                 // progress bars on stderr
};

struct FrontDrop {
  std::string house;   // json_path
  std::string room;    // instance id ("" for a house that failed whole)
  std::string reason;  // e.g. "missing_model"
  std::string detail;  // what exactly, naming the file / piece / value
};

struct FrontImportSummary {
  size_t houses = 0, houses_failed = 0, rooms_seen = 0;
  size_t rooms_written = 0;                   // written by this run
  size_t rooms_kept = 0;                      // already on disk (an earlier run), not rewritten
  size_t models_read = 0, models_cached = 0;  // raw_model.obj parsed / taken from the cache
  std::map<std::string, size_t> rooms_per_split;
  std::map<std::string, size_t> dropped;  // reason -> rooms (houses for "malformed_house")
  std::vector<FrontDrop> drops;           // every drop except "other_room_type"
  std::string to_json() const;
};

// Runs the import. Bad options (missing folders, unreadable model_info / lists / split
// CSV) are InputErrors before any work; bad houses and rooms are drops, never errors.
FrontImportSummary import_3dfront(const FrontImportOptions& opts);

}  // namespace cofs
