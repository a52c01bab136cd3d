// A model opened for sampling: the checkpoint, its Sampler and the path it came from,
// and where the shipped model of a room type lives. Shared by the CLI commands that run
// a trained model and by the server (which keeps one session per room type).
//
// The Sampler holds a reference to the session's LoadedModel, so a session is created
// on the heap and never moved (std::unique_ptr). A session is not thread-safe: callers
// that share one serialise access to it (the server holds one mutex per session).
#pragma once

#include <c10/core/Device.h>

#include <memory>
#include <string>
#include <vector>

#include "model/checkpoint.h"
#include "sample/sampler.h"

namespace cofs {

struct ModelSession {
  LoadedModel model;
  std::unique_ptr<Sampler> sampler;
  std::string path;  // checkpoint path, or a description for in-memory models
};

// The shipped model of a room type: <room>.pt in the first of `dirs` that has it;
// with `dirs` empty: $COFS_MODELS, else <exe>/../models, else ./models. InputError naming
// every folder looked in when none has it (or for an unknown room type).
std::string shipped_model_path(const std::string& room_type,
                               const std::vector<std::string>& dirs = {});

// Loads a checkpoint onto `device`; with `room_type` given, the checkpoint must be a
// model of that room type (InputError otherwise, naming the path).
std::unique_ptr<ModelSession> open_model_session(const std::string& path, const c10::Device& device,
                                                 const std::string& room_type = "");

// A session around a model already in memory (tests, a model just trained).
std::unique_ptr<ModelSession> make_model_session(LoadedModel model, const c10::Device& device,
                                                 const std::string& description);

}  // namespace cofs
