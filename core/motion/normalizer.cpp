// Per-dimension normalisation (normalizer.h): standardisation with numpy's np.std (ddof=0) or
// min-max to [-1, 1]; an incremental float64 fit; save/load as two .npy files plus a json.
#include "core/motion/normalizer.h"

#include <limits>

#include <nlohmann/json.hpp>

#include "core/util/error.h"
#include "core/util/fs.h"
#include "core/util/npy.h"
#include "core/util/json_file.h"

namespace llanim::motion {

namespace {

// A dimension whose std / half-range is below this is treated as constant instead of amplifying
// rounding noise: standardisation gives it scale 1 (it maps to 0), min-max maps it to -1.
constexpr double kConstantScale = 1e-8;

torch::Tensor safe_scale(const torch::Tensor& s) {
  return torch::where(s < kConstantScale, torch::ones_like(s), s);
}

// Min-max to [-1, 1] as scikit-learn's MinMaxScaler((-1, 1)) computes it (the authors' scaler,
// docs/method.md "Profiles and departures"): a constant dimension's range counts as 1, so it maps
// to -1 (center lo + 0.5, half-range 0.5).
void fit_minmax(const torch::Tensor& lo, const torch::Tensor& hi, torch::Tensor& center, torch::Tensor& scale) {
  const auto half = (hi - lo) / 2;
  const auto constant = half < kConstantScale;
  center = torch::where(constant, lo + 0.5, (lo + hi) / 2);
  scale = torch::where(constant, torch::full_like(half, 0.5), half);
}

torch::Tensor as_rows(const torch::Tensor& x, const char* what) {
  if (!x.is_floating_point() || x.dim() != 2)
    throw Error(std::string(what) + ": expected floating-point rows (N, D), got " + c10::str(x.sizes()));
  return x.detach().to(torch::kFloat64);
}

std::filesystem::path with_suffix(const std::filesystem::path& stem, const std::string& suffix) {
  return std::filesystem::path(stem.string() + suffix);
}

}  // namespace

std::optional<Normalizer::Kind> Normalizer::kind_of(const std::string& name) {
  if (name == "standard") return Kind::Standard;
  if (name == "minmax") return Kind::MinMax;
  return std::nullopt;
}

Normalizer::Kind Normalizer::parse_kind(const std::string& name, const std::string& config_key) {
  if (const auto k = kind_of(name)) return *k;
  fail_config(config_key, "unknown normalizer kind '" + name + "' (expected standard or minmax)");
}

std::string Normalizer::kind_name(Kind k) { return k == Kind::Standard ? "standard" : "minmax"; }

Normalizer Normalizer::from(Kind kind, const torch::Tensor& center, const torch::Tensor& scale) {
  if (center.dim() != 1 || scale.sizes() != center.sizes())
    throw Error("Normalizer::from: center and scale must be (D), got " + c10::str(center.sizes()) + " and " +
                c10::str(scale.sizes()));
  if (!(scale.to(torch::kFloat64) > 0).all().item<bool>()) throw Error("Normalizer::from: every scale must be positive");
  Normalizer n;
  n.kind_ = kind;
  n.center_ = center.detach().to(torch::kFloat64).clone();
  n.scale_ = scale.detach().to(torch::kFloat64).clone();
  return n;
}

Normalizer Normalizer::fit(Kind kind, const torch::Tensor& x) {
  const auto d = as_rows(x, "Normalizer::fit");
  if (d.size(0) == 0) throw Error("Normalizer::fit: no rows to fit");
  Normalizer n;
  n.kind_ = kind;
  if (kind == Kind::Standard) {
    n.center_ = d.mean(0);
    n.scale_ = safe_scale((d - n.center_).square().mean(0).sqrt());
  } else {
    fit_minmax(std::get<0>(d.min(0)), std::get<0>(d.max(0)), n.center_, n.scale_);
  }
  return n;
}

// sum_ is the plain sum; sumsq_ is the sum of squared deviations from the running mean (M2),
// merged batch by batch with Chan et al.'s update, so that the variance does not suffer the
// cancellation of sum(x^2)/n - mean^2 on dims with a large mean and a small spread.
Normalizer::Accumulator::Accumulator(Kind kind, int64_t dim) : kind_(kind) {
  if (dim <= 0) throw Error("Normalizer::Accumulator: dimension must be positive, got " + std::to_string(dim));
  const auto o = torch::TensorOptions().dtype(torch::kFloat64);
  sum_ = torch::zeros({dim}, o);
  sumsq_ = torch::zeros({dim}, o);
  min_ = torch::full({dim}, std::numeric_limits<double>::infinity(), o);
  max_ = torch::full({dim}, -std::numeric_limits<double>::infinity(), o);
}

void Normalizer::Accumulator::add(const torch::Tensor& x) {
  const auto d = as_rows(x, "Normalizer::Accumulator::add");
  if (d.size(1) != sum_.numel())
    throw Error("Normalizer::Accumulator::add: rows have " + std::to_string(d.size(1)) +
                " dims, the accumulator " + std::to_string(sum_.numel()));
  const int64_t nb = d.size(0);
  if (nb == 0) return;
  const auto mean_b = d.mean(0);
  const auto m2_b = (d - mean_b).square().sum(0);
  if (count_ == 0) {
    sumsq_ = m2_b;
  } else {
    const auto delta = mean_b - sum_ / static_cast<double>(count_);
    sumsq_ = sumsq_ + m2_b + delta.square() * (static_cast<double>(count_) * nb / (count_ + nb));
  }
  sum_ = sum_ + d.sum(0);
  count_ += nb;
  min_ = torch::minimum(min_, std::get<0>(d.min(0)));
  max_ = torch::maximum(max_, std::get<0>(d.max(0)));
}

Normalizer Normalizer::Accumulator::finish() const {
  if (count_ == 0) throw Error("Normalizer::Accumulator: no rows were added");
  Normalizer n;
  n.kind_ = kind_;
  if (kind_ == Kind::Standard) {
    n.center_ = sum_ / static_cast<double>(count_);
    n.scale_ = safe_scale((sumsq_ / static_cast<double>(count_)).sqrt());
  } else {
    fit_minmax(min_, max_, n.center_, n.scale_);
  }
  return n;
}

Normalizer Normalizer::with_min_scale(double floor) const {
  Normalizer n = *this;
  if (n.scale_.defined()) n.scale_ = n.scale_.clamp_min(floor);
  return n;
}

torch::Tensor Normalizer::normalize(const torch::Tensor& x) const {
  if (!center_.defined()) throw Error("Normalizer::normalize: the normalizer was not fitted");
  if (x.dim() < 1 || x.size(-1) != dim())
    throw Error("Normalizer::normalize: expected (..., " + std::to_string(dim()) + "), got " + c10::str(x.sizes()));
  return (x - center_.to(x.scalar_type())) / scale_.to(x.scalar_type());
}

torch::Tensor Normalizer::denormalize(const torch::Tensor& x) const {
  if (!center_.defined()) throw Error("Normalizer::denormalize: the normalizer was not fitted");
  if (x.dim() < 1 || x.size(-1) != dim())
    throw Error("Normalizer::denormalize: expected (..., " + std::to_string(dim()) + "), got " + c10::str(x.sizes()));
  return x * scale_.to(x.scalar_type()) + center_.to(x.scalar_type());
}

void Normalizer::save(const std::filesystem::path& stem) const {
  if (!center_.defined()) throw Error(stem.string() + ": cannot save a normalizer that was not fitted");
  npy::save(with_suffix(stem, ".center.npy"), center_);
  npy::save(with_suffix(stem, ".scale.npy"), scale_);
  // The json goes last: its presence says the pair beside it is complete.
  const nlohmann::json j = {{"kind", kind_name(kind_)}, {"dim", dim()}};
  fs_util::write_file_atomic(with_suffix(stem, ".json"), j.dump(1) + "\n");
}

Normalizer Normalizer::load(const std::filesystem::path& stem) {
  const auto jpath = with_suffix(stem, ".json");
  const nlohmann::json j = read_json_file(jpath);
  if (!j.is_object() || !j.contains("kind") || !j["kind"].is_string())
    fail(jpath, "expected an object with a string \"kind\" (standard or minmax)");
  Normalizer n;
  const auto kind = kind_of(j["kind"].get<std::string>());
  if (!kind) fail(jpath, "unknown normalizer kind '" + j["kind"].get<std::string>() + "' (expected standard or minmax)");
  n.kind_ = *kind;
  const auto read = [](const std::filesystem::path& p) {
    auto t = npy::load(p);
    if (t.dim() != 1 || !t.is_floating_point()) fail(p, "expected a 1-D float array, got shape " + c10::str(t.sizes()));
    return t.to(torch::kFloat64);
  };
  const auto cpath = with_suffix(stem, ".center.npy"), spath = with_suffix(stem, ".scale.npy");
  n.center_ = read(cpath);
  n.scale_ = read(spath);
  if (n.scale_.numel() != n.center_.numel())
    fail(spath, std::to_string(n.scale_.numel()) + " values, but " + cpath.filename().string() +
                    " has " + std::to_string(n.center_.numel()));
  if (j.contains("dim") && (!j["dim"].is_number_integer() || j["dim"].get<int64_t>() != n.dim()))
    fail(jpath, "\"dim\" disagrees with " + cpath.filename().string() + " (" + std::to_string(n.dim()) + " values)");
  if (!torch::isfinite(n.center_).all().item<bool>()) fail(cpath, "non-finite values");
  if (!(torch::isfinite(n.scale_).all().item<bool>() && (n.scale_ > 0).all().item<bool>()))
    fail(spath, "scales must be finite and positive");
  return n;
}

}  // namespace llanim::motion
