// Feature normalisation (core/motion/normalizer.h): standard and min-max fits, invertibility,
// incremental fitting, constant dimensions and save/load.
#include <fstream>

#include "core/motion/normalizer.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "core/util/npy.h"
#include "tests/test_util.h"

namespace llanim::motion {
namespace {

using testing::ScratchDir;

// (N, 5) rows with different means and spreads; dim 3 is constant.
torch::Tensor data(int64_t n, uint64_t seed) {
  torch::manual_seed(seed);
  auto x = torch::randn({n, 5}, torch::kFloat64) * torch::tensor({1.0, 10.0, 0.01, 0.0, 3.0}, torch::kFloat64) +
           torch::tensor({0.0, 100.0, -5.0, 7.25, 1e3}, torch::kFloat64);
  return x;
}

TEST(Normalizer, StandardMatchesNumpyDefinitions) {
  const auto x = data(1000, 1);
  const auto n = Normalizer::fit(Normalizer::Kind::Standard, x);
  EXPECT_EQ(n.dim(), 5);
  EXPECT_TENSOR_NEAR(n.center(), x.mean(0), 1e-12);
  // np.std: population (ddof = 0).
  const auto pop = ((x - x.mean(0)).square().sum(0) / 1000).sqrt();
  EXPECT_NEAR(n.scale()[1].item<double>(), pop[1].item<double>(), 1e-12);
  EXPECT_NE(n.scale()[1].item<double>(), x.std(0, /*unbiased=*/true)[1].item<double>());
  EXPECT_EQ(n.scale()[3].item<double>(), 1.0);  // constant dim
  const auto z = n.normalize(x);
  const auto zm = z.mean(0), zs = ((z - zm).square().mean(0)).sqrt();
  for (int d : {0, 1, 2, 4}) {
    EXPECT_NEAR(zm[d].item<double>(), 0.0, 1e-9) << d;
    EXPECT_NEAR(zs[d].item<double>(), 1.0, 1e-9) << d;
  }
  EXPECT_NEAR(z.select(1, 3).abs().max().item<double>(), 0.0, 1e-12);  // constant dim -> 0
}

TEST(Normalizer, MinMaxMapsToUnitRange) {
  const auto x = data(500, 2);
  const auto n = Normalizer::fit(Normalizer::Kind::MinMax, x);
  const auto z = n.normalize(x);
  EXPECT_LE(z.abs().max().item<double>(), 1.0 + 1e-12);
  for (int d : {0, 1, 2, 4}) {
    EXPECT_NEAR(std::get<0>(z.select(1, d).min(0)).item<double>(), -1.0, 1e-12);
    EXPECT_NEAR(std::get<0>(z.select(1, d).max(0)).item<double>(), 1.0, 1e-12);
  }
  // A constant dimension maps to -1 with a range of 1, as scikit-learn's MinMaxScaler((-1, 1)).
  EXPECT_EQ(n.scale()[3].item<double>(), 0.5);
  EXPECT_EQ(n.center()[3].item<double>(), 7.75);
  EXPECT_NEAR(z.select(1, 3).max().item<double>(), -1.0, 1e-12);
  EXPECT_NEAR(z.select(1, 3).min().item<double>(), -1.0, 1e-12);
  EXPECT_TENSOR_NEAR(n.denormalize(z), x, 1e-9);
}

TEST(Normalizer, InvertibleInFloat32) {
  const auto x = data(300, 3).to(torch::kFloat32);
  for (auto kind : {Normalizer::Kind::Standard, Normalizer::Kind::MinMax}) {
    const auto n = Normalizer::fit(kind, x);
    const auto z = n.normalize(x);
    EXPECT_EQ(z.scalar_type(), torch::kFloat32);
    const auto back = n.denormalize(z);
    // Relative to the magnitude (dim 4 is ~1000).
    EXPECT_LE(((back - x).abs() / x.abs().clamp_min(1.0)).max().item<double>(), 1e-6);
    // Leading dims are free.
    EXPECT_TENSOR_NEAR(n.normalize(x.view({3, 100, 5})).view({300, 5}), z, 0.0);
  }
}

TEST(Normalizer, AccumulatorEqualsOneShotFit) {
  const auto x = data(1000, 4);
  for (auto kind : {Normalizer::Kind::Standard, Normalizer::Kind::MinMax}) {
    Normalizer::Accumulator acc(kind, 5);
    int64_t start = 0;
    for (int64_t len : {1, 250, 0, 400, 349}) {
      acc.add(x.narrow(0, start, len).to(torch::kFloat32).to(torch::kFloat64));
      start += len;
    }
    ASSERT_EQ(start, 1000);
    const auto inc = acc.finish();
    const auto one = Normalizer::fit(kind, x.to(torch::kFloat32).to(torch::kFloat64));
    EXPECT_EQ(inc.kind(), kind);
    EXPECT_TENSOR_NEAR(inc.center(), one.center(), 1e-10);
    EXPECT_TENSOR_NEAR(inc.scale(), one.scale(), 1e-10);
  }
  // Constant dims stay constant under incremental fitting despite the large mean.
  Normalizer::Accumulator acc(Normalizer::Kind::Standard, 5);
  acc.add(x.narrow(0, 0, 10));
  acc.add(x.narrow(0, 10, 990));
  EXPECT_EQ(acc.finish().scale()[3].item<double>(), 1.0);
  EXPECT_THROW(Normalizer::Accumulator(Normalizer::Kind::Standard, 5).finish(), Error);
  EXPECT_THROW(acc.add(torch::zeros({3, 4}, torch::kFloat64)), Error);
}

TEST(Normalizer, SaveLoadRoundTrip) {
  ScratchDir dir;
  const auto x = data(100, 5);
  for (auto kind : {Normalizer::Kind::Standard, Normalizer::Kind::MinMax}) {
    const auto n = Normalizer::fit(kind, x);
    const auto stem = dir / ("norm." + Normalizer::kind_name(kind));  // a dot in the stem
    n.save(stem);
    EXPECT_TRUE(std::filesystem::exists(stem.string() + ".center.npy"));
    EXPECT_TRUE(std::filesystem::exists(stem.string() + ".scale.npy"));
    EXPECT_NE(fs_util::read_file(stem.string() + ".json").find("\"kind\": \"" + Normalizer::kind_name(kind) + "\""), std::string::npos);
    const auto back = Normalizer::load(stem);
    EXPECT_EQ(back.kind(), kind);
    EXPECT_TRUE(torch::equal(back.center(), n.center()));
    EXPECT_TRUE(torch::equal(back.scale(), n.scale()));
  }
}

TEST(Normalizer, LoadErrorsNameTheFile) {
  ScratchDir dir;
  const auto n = Normalizer::fit(Normalizer::Kind::Standard, data(20, 6));
  const auto stem = dir / "n";
  const auto message = [&]() -> std::string {
    try {
      Normalizer::load(stem);
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(message().find("n.json"), std::string::npos);  // nothing saved yet
  n.save(stem);
  { std::ofstream(stem.string() + ".json") << "{\"kind\": \"zscore\"}"; }
  EXPECT_NE(message().find("n.json"), std::string::npos);
  EXPECT_NE(message().find("zscore"), std::string::npos);
  n.save(stem);
  npy::save(stem.string() + ".scale.npy", torch::ones({4}, torch::kFloat64));
  EXPECT_NE(message().find("n.scale.npy"), std::string::npos);
  npy::save(stem.string() + ".scale.npy", -torch::ones({5}, torch::kFloat64));
  EXPECT_NE(message().find("n.scale.npy"), std::string::npos);
  EXPECT_THROW(Normalizer::parse_kind("zscore", "motion.normalizer"), Error);
  EXPECT_FALSE(Normalizer::kind_of("zscore").has_value());
  EXPECT_EQ(Normalizer::parse_kind("minmax", "motion.normalizer"), Normalizer::Kind::MinMax);
}

}  // namespace
}  // namespace llanim::motion
