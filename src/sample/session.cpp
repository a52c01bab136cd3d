// Opening models for sampling (see session.h).
#include "sample/session.h"

#include <spdlog/spdlog.h>

#include <cstdlib>
#include <filesystem>

#include "core/error.h"
#include "layout/room_type.h"

namespace cofs {

namespace fs = std::filesystem;

std::string shipped_model_path(const std::string& room_type_name,
                               const std::vector<std::string>& dirs) {
  const std::string name = room_type(room_type_name).name + ".pt";
  std::vector<fs::path> look;
  for (const auto& d : dirs) look.emplace_back(d);
  if (look.empty()) {
    if (const char* env = std::getenv("COFS_MODELS")) look.emplace_back(env);
    std::error_code ec;
    const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
    if (!ec) look.push_back(exe.parent_path().parent_path() / "models");
    look.emplace_back("models");
  }
  std::string tried;
  for (const auto& d : look) {
    std::error_code ec;
    if (fs::is_regular_file(d / name, ec)) return (d / name).string();
    tried += (tried.empty() ? "" : ", ") + d.string();
  }
  throw InputError("no shipped model for " + room_type_name + " (looked for " + name + " in " +
                   tried + ")");
}

std::unique_ptr<ModelSession> make_model_session(LoadedModel model, const c10::Device& device,
                                                 const std::string& description) {
  auto s = std::make_unique<ModelSession>();
  s->model = std::move(model);
  s->path = description;
  s->sampler = std::make_unique<Sampler>(s->model, device);
  return s;
}

std::unique_ptr<ModelSession> open_model_session(const std::string& path, const c10::Device& device,
                                                 const std::string& room_type_name) {
  LoadedModel m = load_checkpoint(path, device);
  if (!room_type_name.empty() && room_type(room_type_name).name != m.meta.room_type) {
    throw InputError(path + " is a " + m.meta.room_type + " model, not " + room_type_name);
  }
  auto s = make_model_session(std::move(m), device, path);
  spdlog::info("model {} ({}, {} classes, up to {} objects)", s->path, s->model.meta.room_type,
               s->model.meta.config.n_classes, s->model.meta.config.max_objects);
  return s;
}

}  // namespace cofs
