// Training checkpoints (see checkpoint.h): weights as a pickled dict of named tensors, optimiser
// and RNG state as LibTorch archives, the iterator position as JSON.
#include "train/checkpoint.h"

#include <ATen/CPUGeneratorImpl.h>
#include <nlohmann/json.hpp>

#include "core/util/error.h"
#include "core/util/fs.h"
#include "core/util/json_file.h"

namespace llanim::train {

namespace {

// Runs `f`, turning LibTorch's multi-line c10::Error into a one-line error naming `path`.
template <class F>
auto named_errors(const fs::path& path, const std::string& what, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    std::string msg = e.what();
    msg = msg.substr(0, msg.find('\n'));
    fail(path, what + " (" + msg + ")");
  }
}

}  // namespace

std::map<std::string, torch::Tensor> named_state(const torch::nn::Module& module) {
  std::map<std::string, torch::Tensor> out;
  for (const auto& p : module.named_parameters()) out[p.key()] = p.value().detach().cpu();
  for (const auto& b : module.named_buffers()) out[b.key()] = b.value().detach().cpu();
  return out;
}

void save_checkpoint(const fs::path& dir, const torch::nn::Module& module,
                     const torch::optim::Optimizer* optimizer, const TrainingState& state) {
  fs_util::produce_atomic(dir, [&](const fs::path& tmp) {
    fs::create_directories(tmp);
    c10::Dict<std::string, torch::Tensor> dict;
    for (const auto& [name, t] : named_state(module)) dict.insert(name, t.contiguous());
    const std::vector<char> bytes = torch::pickle_save(c10::IValue(dict));
    fs_util::write_file_atomic(tmp / "model.pt", std::string(bytes.begin(), bytes.end()));
    if (optimizer) {
      torch::serialize::OutputArchive ar;
      optimizer->save(ar);
      ar.save_to((tmp / "optimizer.pt").string());
    }
    {
      auto gen = at::detail::getDefaultCPUGenerator();
      torch::Tensor rng;
      {
        std::lock_guard<std::mutex> lock(gen.mutex());
        rng = gen.get_state();
      }
      torch::serialize::OutputArchive ar;
      ar.write("cpu", rng);
      ar.save_to((tmp / "rng.pt").string());
    }
    if (!state.extra.empty()) {
      torch::serialize::OutputArchive ar;
      std::vector<std::string> names;
      for (const auto& [name, t] : state.extra) {
        ar.write("t." + name, t);
        names.push_back(name);
      }
      ar.write("names", c10::IValue(c10::List<std::string>(names)));
      ar.save_to((tmp / "extra.pt").string());
    }
    nlohmann::json j;
    j["epoch"] = state.epoch;
    j["step"] = state.step;
    j["global_step"] = state.global_step;
    j["best_val"] = std::isfinite(state.best_val) ? nlohmann::json(state.best_val) : nlohmann::json();
    j["val"] = state.val ? nlohmann::json(*state.val) : nlohmann::json();
    j["config_hash"] = state.config_hash;
    j["world_size"] = state.world_size;
    // state.json last: a directory with it is complete.
    fs_util::write_file_atomic(tmp / "state.json", j.dump(2) + "\n");
  });
}

std::map<std::string, torch::Tensor> load_weights(const fs::path& path) {
  const fs::path file = fs::is_directory(path) ? path / "model.pt" : path;
  const std::string bytes = fs_util::read_file(file);
  if (bytes.empty()) fail(file, "empty weights file");
  const c10::IValue v = named_errors(file, "not a readable weights file (truncated?)", [&] {
    return torch::pickle_load(std::vector<char>(bytes.begin(), bytes.end()));
  });
  if (!v.isGenericDict()) fail(file, "weights file does not hold a dict of tensors");
  std::map<std::string, torch::Tensor> out;
  for (const auto& kv : v.toGenericDict()) {
    if (!kv.key().isString() || !kv.value().isTensor())
      fail(file, "weights file does not hold a dict of name -> tensor");
    out[kv.key().toStringRef()] = kv.value().toTensor();
  }
  return out;
}

void assign_weights(torch::nn::Module& module, const std::map<std::string, torch::Tensor>& weights,
                    const std::string& source) {
  torch::NoGradGuard no_grad;
  std::map<std::string, torch::Tensor> targets;
  for (auto& p : module.named_parameters()) targets[p.key()] = p.value();
  for (auto& b : module.named_buffers()) targets[b.key()] = b.value();
  for (const auto& [name, t] : targets) {
    auto it = weights.find(name);
    if (it == weights.end()) {
      // The gesture model's `output_hold` buffer came in 2026-12; checkpoints from before it held
      // every constant dimension at 0, which is its default.
      if (name == "output_hold") continue;
      throw Error(source + ": missing tensor '" + name + "'");
    }
    if (it->second.sizes() != t.sizes()) {
      std::ostringstream os;
      os << source << ": tensor '" << name << "' has shape " << it->second.sizes() << ", the model expects "
         << t.sizes();
      throw Error(os.str());
    }
    t.copy_(it->second);
  }
  for (const auto& kv : weights)
    if (!targets.count(kv.first))
      throw Error(source + ": unexpected tensor '" + kv.first + "' (a different model configuration?)");
}

TrainingState read_training_state(const fs::path& dir) {
  const fs::path state_file = dir / "state.json";
  if (!fs::exists(state_file)) fail(dir, "not a complete checkpoint (no state.json)");
  const nlohmann::json j = read_json_file(state_file);
  TrainingState s;
  try {
    s.epoch = j.at("epoch").get<int64_t>();
    s.step = j.at("step").get<int64_t>();
    s.global_step = j.at("global_step").get<int64_t>();
    if (!j.at("best_val").is_null()) s.best_val = j.at("best_val").get<double>();
    if (!j.at("val").is_null()) s.val = j.at("val").get<double>();
    s.config_hash = j.value("config_hash", "");
    s.world_size = j.value("world_size", int64_t{1});
  } catch (const nlohmann::json::exception& e) {
    fail(state_file, "missing or malformed field: " + json_error_text(e));
  }
  for (const auto& [name, v] : {std::pair<const char*, int64_t>{"epoch", s.epoch}, {"step", s.step}, {"global_step", s.global_step}})
    if (v < 0) fail(state_file, std::string(name) + " is " + std::to_string(v) + ", but must not be negative (was the file edited?)");
  if (s.world_size < 1) fail(state_file, "world_size is " + std::to_string(s.world_size) + ", but must be at least 1");
  return s;
}

TrainingState load_checkpoint(const fs::path& dir, torch::nn::Module& module,
                              torch::optim::Optimizer* optimizer) {
  TrainingState s = read_training_state(dir);
  assign_weights(module, load_weights(dir / "model.pt"), (dir / "model.pt").string());
  if (optimizer) {
    const fs::path f = dir / "optimizer.pt";
    if (!fs::exists(f)) fail(f, "missing (the checkpoint holds weights only; cannot resume from it)");
    named_errors(f, "not a readable optimiser state (truncated?)", [&] {
      torch::serialize::InputArchive ar;
      ar.load_from(f.string());
      optimizer->load(ar);
      return 0;
    });
  }
  const fs::path xf = dir / "extra.pt";
  if (fs::exists(xf)) {
    named_errors(xf, "not a readable archive (truncated?)", [&] {
      torch::serialize::InputArchive ar;
      ar.load_from(xf.string());
      c10::IValue names;
      ar.read("names", names);
      for (const auto& n : names.toList()) {
        torch::Tensor t;
        const std::string name = c10::IValue(n).toStringRef();
        ar.read("t." + name, t);
        s.extra[name] = t;
      }
      return 0;
    });
  }
  const fs::path rf = dir / "rng.pt";
  if (fs::exists(rf)) {
    named_errors(rf, "not a readable RNG state (truncated?)", [&] {
      torch::serialize::InputArchive ar;
      ar.load_from(rf.string());
      torch::Tensor rng;
      ar.read("cpu", rng);
      auto gen = at::detail::getDefaultCPUGenerator();
      std::lock_guard<std::mutex> lock(gen.mutex());
      gen.set_state(rng);
      return 0;
    });
  }
  return s;
}

fs::path resolve_checkpoint(const fs::path& run_dir, const std::string& which) {
  if (which == "best" || which == "last") {
    const fs::path pointer = run_dir / "checkpoints" / which;
    if (!fs::exists(pointer))
      fail(run_dir, "has no '" + which + "' checkpoint (no " + (fs::path("checkpoints") / which).string() + ")");
    std::string name = fs_util::read_file(pointer);
    while (!name.empty() && (name.back() == '\n' || name.back() == '\r' || name.back() == ' ')) name.pop_back();
    const fs::path dir = run_dir / "checkpoints" / name;
    if (!fs::exists(dir / "state.json")) fail(dir, "checkpoint named by " + pointer.string() + " is missing or incomplete");
    return dir;
  }
  const fs::path p(which);
  if (!fs::exists(p)) fail(p, "checkpoint not found (expected best, last or a path)");
  return p;
}

void set_checkpoint_pointer(const fs::path& run_dir, const std::string& which, const fs::path& dir) {
  fs_util::write_file_atomic(run_dir / "checkpoints" / which, dir.filename().string() + "\n");
}

}  // namespace llanim::train
