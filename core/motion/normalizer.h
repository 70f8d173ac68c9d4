// Per-dimension feature normalisation, fitted on the training split and stored with the cache:
// standardisation (mean/std, the paper's choice) or min-max to [-1, 1] (the UEA release's).
// Exactly invertible: denormalize(normalize(x)) == x up to float rounding.
#pragma once

#include <filesystem>
#include <optional>
#include <string>

#include <torch/torch.h>

namespace llanim::motion {

class Normalizer {
 public:
  enum class Kind { Standard, MinMax };

  Normalizer() = default;
  // From known statistics (e.g. another tool's fitted scaler): center, scale (D) > 0.
  static Normalizer from(Kind kind, const torch::Tensor& center, const torch::Tensor& scale);
  // x: (N, D) rows of training data. Constant dimensions get scale 1 (std: they map to 0) or
  // map to -1 (minmax, as scikit-learn's MinMaxScaler((-1, 1)) does).
  static Normalizer fit(Kind kind, const torch::Tensor& x);
  // Incremental fit over several clips (one pass, float64 accumulators).
  class Accumulator {
   public:
    Accumulator(Kind kind, int64_t dim);
    void add(const torch::Tensor& x);  // x: (N, D)
    Normalizer finish() const;
   private:
    Kind kind_;
    torch::Tensor sum_, sumsq_, min_, max_;
    int64_t count_ = 0;
  };

  // A copy whose scales are at least `floor` (so a nearly constant dimension is not blown up
  // into unit-variance noise).
  Normalizer with_min_scale(double floor) const;

  // x: (..., D) -> same shape.
  torch::Tensor normalize(const torch::Tensor& x) const;
  torch::Tensor denormalize(const torch::Tensor& x) const;

  Kind kind() const { return kind_; }
  int64_t dim() const { return center_.numel(); }
  const torch::Tensor& center() const { return center_; }   // mean, or (min+max)/2; (D) float64
  const torch::Tensor& scale() const { return scale_; }     // std, or (max-min)/2; (D) float64

  // A directory-free single file: .npy pair written as "<stem>.center.npy"/"<stem>.scale.npy"
  // plus the kind in "<stem>.json".
  void save(const std::filesystem::path& stem) const;
  static Normalizer load(const std::filesystem::path& stem);

  // "standard" | "minmax"; nullopt for another name.
  static std::optional<Kind> kind_of(const std::string& name);
  // The same for a config value: Error naming `config_key` for another name.
  static Kind parse_kind(const std::string& name, const std::string& config_key);
  static std::string kind_name(Kind k);

 private:
  Kind kind_ = Kind::Standard;
  torch::Tensor center_, scale_;
};

}  // namespace llanim::motion
