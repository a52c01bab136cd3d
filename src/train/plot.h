// PNG plot of a training log (train_log.jsonl): train loss and validation NLL per token
// against the step, drawn with cairo.
#pragma once

#include <filesystem>

namespace cofs {

void plot_training_log(const std::filesystem::path& log_jsonl, const std::filesystem::path& png);

}  // namespace cofs
