// metrics.jsonl reading and truncation (metrics_log.h). Torch-free.
#include "train/metrics_log.h"

#include <sstream>

#include <nlohmann/json.hpp>

#include "core/util/error.h"
#include "core/util/fs.h"

namespace llanim::train {

namespace fs = std::filesystem;

std::vector<MetricsRecord> read_metrics_log(const fs::path& file) {
  std::istringstream in(fs_util::read_file(file));
  std::vector<MetricsRecord> out;
  std::string line;
  size_t lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty()) continue;
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(line);
    } catch (const nlohmann::json::exception&) {
      fail(file, "line " + std::to_string(lineno) + " is not JSON");
    }
    if (!j.is_object() || !j.contains("step") || !j["step"].is_number()) continue;
    MetricsRecord r;
    r.step = j["step"].get<int64_t>();
    if (j.contains("epoch") && j["epoch"].is_number()) r.epoch = j["epoch"].get<int64_t>();
    for (const auto& [k, v] : j.items())
      if (k != "step" && k != "epoch" && v.is_number()) r.values[k] = v.get<double>();
    out.push_back(std::move(r));
  }
  return out;
}

void truncate_metrics_log(const fs::path& file, int64_t global_step) {
  if (!fs::exists(file)) return;
  std::istringstream in(fs_util::read_file(file));
  std::string line, kept;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    try {
      const auto j = nlohmann::json::parse(line);
      if (j.value("step", int64_t{0}) > global_step) continue;
    } catch (const nlohmann::json::exception&) {
      continue;  // a line cut by the interruption
    }
    kept += line + "\n";
  }
  fs_util::write_file_atomic(file, kept);
}

}  // namespace llanim::train
