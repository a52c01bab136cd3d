// Lazily loaded, per-room-type locked models (see models.h).
#include "serve/models.h"

#include <c10/core/Device.h>

#include "core/error.h"
#include "layout/room_type.h"
#include "sample/session.h"

namespace cofs {

ModelRegistry::ModelRegistry(std::vector<std::string> dirs) : dirs_(std::move(dirs)) {}
ModelRegistry::~ModelRegistry() = default;

ModelRegistry::Slot& ModelRegistry::slot(const std::string& rt) {
  const std::string name = room_type(rt).name;  // InputError for an unknown room type
  std::lock_guard<std::mutex> lock(mu_);
  auto& s = slots_[name];
  if (!s) s = std::make_unique<Slot>();
  return *s;
}

void ModelRegistry::insert(const std::string& rt, std::unique_ptr<ModelSession> session) {
  Slot& s = slot(rt);
  std::lock_guard<std::timed_mutex> lock(s.mu);
  s.session = std::move(session);
}

void ModelRegistry::with_model(const std::string& rt, const Deadline& deadline,
                               const std::function<void(ModelSession&)>& fn) {
  Slot& s = slot(rt);
  std::unique_lock<std::timed_mutex> lock(s.mu, std::defer_lock);
  if (!deadline.is_set()) {
    lock.lock();
  } else if (!lock.try_lock_until(deadline.at)) {
    throw DeadlineExceeded(
        "waiting for the " + room_type(rt).name + " model, busy with earlier requests",
        deadline.limit_s);
  }
  if (!s.session)
    s.session = open_model_session(shipped_model_path(rt, dirs_), c10::Device(c10::kCPU), rt);
  fn(*s.session);
}

ModelInfo ModelRegistry::info(const std::string& rt) {
  Slot& s = slot(rt);
  ModelInfo i;
  {
    std::unique_lock<std::timed_mutex> lock(s.mu, std::try_to_lock);
    if (!lock.owns_lock()) {  // busy, so it is loaded (or loading)
      i.available = i.loaded = true;
      return i;
    }
    if (s.session) {
      i.available = i.loaded = true;
      i.path = s.session->path;
      return i;
    }
  }
  try {
    i.path = shipped_model_path(rt, dirs_);
    i.available = true;
  } catch (const InputError&) {
    i.available = false;
  }
  return i;
}

}  // namespace cofs
