// The server's models: one ModelSession per room type, loaded lazily from the shipped
// models (<dir>/<room>.pt) on first use, or installed in memory (tests). Each session
// has its own mutex: with_model() runs a request's model work with that room's model
// locked, so concurrent requests for one room type are serialised (whisper.cpp's server
// does the same) while other room types proceed. A request waits for the lock until its
// deadline at most (sample/deadline.h): one queued behind a long request times out
// instead of waiting unbounded, and the lock is released whenever the work throws.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "sample/deadline.h"

namespace cofs {

struct ModelSession;

struct ModelInfo {
  bool available = false;  // loaded, or a checkpoint file was found
  bool loaded = false;
  std::string path;  // checkpoint path (or description) when available
};

class ModelRegistry {
 public:
  // dirs: folders searched for <room>.pt (empty: shipped_model_path's default search).
  explicit ModelRegistry(std::vector<std::string> dirs = {});
  ~ModelRegistry();
  ModelRegistry(const ModelRegistry&) = delete;
  ModelRegistry& operator=(const ModelRegistry&) = delete;

  // Installs a session for a room type (replacing any); lazily loaded ones come from disk.
  void insert(const std::string& room_type, std::unique_ptr<ModelSession> session);
  // Runs fn with the room type's model locked, loading it first if needed. InputError for
  // an unknown room type or when it has no model; DeadlineExceeded when the lock is not
  // free by `deadline` (Deadline{}: wait as long as it takes).
  void with_model(const std::string& room_type, const Deadline& deadline,
                  const std::function<void(ModelSession&)>& fn);
  ModelInfo info(const std::string& room_type);

 private:
  struct Slot {
    std::timed_mutex mu;  // guards session (loading and every use)
    std::unique_ptr<ModelSession> session;
  };
  Slot& slot(const std::string& room_type);

  std::vector<std::string> dirs_;
  std::mutex mu_;  // guards slots_ (the map, not the sessions)
  std::map<std::string, std::unique_ptr<Slot>> slots_;
};

}  // namespace cofs
