// A run's metrics.jsonl (docs/formats.md): one JSON object per line, appended by training. Every
// line has "step" (optimiser steps so far) and "epoch"; training lines add "loss", the loss terms,
// "lr", "grad_norm" and "frames_per_s", validation lines "val_loss", "val_<term>", "static_loss"
// and "static_<term>". The report draws its training curves from it.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace llanim::train {

struct MetricsRecord {
  int64_t step = 0;
  std::optional<int64_t> epoch;
  std::map<std::string, double> values;  // every other numeric field
};

// The records of a metrics.jsonl in file order; lines without "step" are skipped. Error naming
// the file and line for a line that is not JSON.
std::vector<MetricsRecord> read_metrics_log(const std::filesystem::path& file);

// Drops the lines logged after `global_step` (a resumed run logs them again) and a last line cut
// by an interruption; rewrites the file atomically. Nothing happens when the file does not exist.
void truncate_metrics_log(const std::filesystem::path& file, int64_t global_step);

}  // namespace llanim::train
