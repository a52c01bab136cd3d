// An ATISS-format dataset folder: room folders, dataset_stats.txt, and a split CSV.
//
// Layout on disk (what ATISS preprocessing writes, and what `cofs synth` writes):
//   <dir>/dataset_stats.txt
//   <dir>/splits.csv                       rows "instanceid,split" (train/val/test), no header
//   <dir>/<json_basename>_<instanceid>/boxes.npz (+ room_mask.png)
// A room belongs to a split when dirname.split("_")[1] is listed with it in the CSV.
// Rooms are listed at open() and loaded lazily by load(i).
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "data/dataset_stats.h"
#include "layout/layout.h"

namespace cofs {

// Reads a split CSV: instanceid -> split name. `where` prefixes errors.
std::map<std::string, std::string> parse_split_csv(std::string_view text, const std::string& where);
std::string format_split_csv(const std::vector<std::pair<std::string, std::string>>& rows);

struct DatasetOptions {
  std::vector<std::string> splits = {"train", "val"};  // which splits to list
  std::filesystem::path split_csv;   // default: <dir>/splits.csv, else the only *.csv in dir
  std::filesystem::path stats_path;  // default: <dir>/dataset_stats.txt
};

class Dataset {
 public:
  // Throws InputError for a missing folder, stats or CSV, or no room in the splits.
  static Dataset open(const std::filesystem::path& dir, const DatasetOptions& opts = {});

  size_t size() const { return rooms_.size(); }
  const std::string& room_name(size_t i) const { return rooms_[i]; }  // folder name
  std::filesystem::path room_path(size_t i) const { return dir_ / rooms_[i]; }
  const std::string& split_of(size_t i) const { return splits_[i]; }
  Layout load(size_t i) const;  // reads boxes.npz; errors name the room folder
  // Every room, in order, less those with more than max_objects objects (a warning counts
  // them): the rooms a model of that capacity trains on. `what` names the progress bar
  // and the warning; quiet: no progress bar.
  std::vector<Layout> load_all(int max_objects, const std::string& what, bool quiet = false) const;
  const DatasetStats& stats() const { return stats_; }
  const std::filesystem::path& dir() const { return dir_; }

 private:
  std::filesystem::path dir_;
  DatasetStats stats_;
  std::vector<std::string> rooms_;   // sorted folder names
  std::vector<std::string> splits_;  // split of each room
};

struct SplitFractions {
  double train = 0.8, val = 0.1;  // test = the rest
};

// Writes a complete dataset atomically (staging folder renamed at the end): one folder
// per room named "<basename>_<scene_id>", the split CSV (deterministic from `seed`), and
// dataset_stats.txt computed on train+val. Layout::scene_id must be unique, without "_".
void write_dataset(const std::filesystem::path& out, const std::vector<Layout>& rooms,
                   const std::string& room_type_name, const SplitFractions& fractions,
                   uint64_t seed, bool overwrite, const std::string& basename = "synth");

}  // namespace cofs
