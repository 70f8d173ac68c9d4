// Rotation conversions (core/motion/rotations.h): Euler <-> matrix in all six orders, 6D, and
// the gradient of the 6D -> matrix map.
#include <cmath>

#include "core/motion/rotations.h"
#include "core/util/error.h"
#include "tests/test_util.h"

namespace llanim::motion {
namespace {

using testing::max_abs_diff;

const std::vector<std::string> kOrders = {"XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"};

torch::Tensor random_rotations(int64_t n, torch::ScalarType dtype = torch::kFloat64) {
  torch::manual_seed(7);
  return sixd_to_matrix(torch::randn({n, 6}, torch::kFloat64)).to(dtype);
}

torch::Tensor deg(double d) { return torch::tensor(d * M_PI / 180.0, torch::kFloat64); }

TEST(Rotations, AxisRotationKnownValues) {
  const auto x = torch::tensor({1.0, 0.0, 0.0}, torch::kFloat64);
  const auto y = torch::tensor({0.0, 1.0, 0.0}, torch::kFloat64);
  const auto z = torch::tensor({0.0, 0.0, 1.0}, torch::kFloat64);
  EXPECT_TENSOR_NEAR(torch::mv(axis_rotation('Z', deg(90)), x), y, 1e-15);
  EXPECT_TENSOR_NEAR(torch::mv(axis_rotation('X', deg(90)), y), z, 1e-15);
  EXPECT_TENSOR_NEAR(torch::mv(axis_rotation('Y', deg(90)), z), x, 1e-15);
  // Batched over leading dims, dtype kept.
  const auto R = axis_rotation('X', torch::zeros({2, 5}, torch::kFloat32));
  EXPECT_EQ(R.sizes(), (std::vector<int64_t>{2, 5, 3, 3}));
  EXPECT_EQ(R.scalar_type(), torch::kFloat32);
  EXPECT_TENSOR_NEAR(R[1][3], torch::eye(3), 0.0);
  EXPECT_THROW(axis_rotation('W', deg(1)), Error);
}

TEST(Rotations, EulerIsProductInChannelOrder) {
  torch::manual_seed(1);
  const auto ang = torch::randn({4, 3}, torch::kFloat64);
  for (const auto& order : kOrders) {
    const auto expected = torch::matmul(
        torch::matmul(axis_rotation(order[0], ang.select(1, 0)), axis_rotation(order[1], ang.select(1, 1))),
        axis_rotation(order[2], ang.select(1, 2)));
    {
      SCOPED_TRACE(::testing::Message() << order);
      EXPECT_TENSOR_NEAR(euler_to_matrix(ang, order), expected, 1e-14);
    }
  }
  // ZXY (the GENEA order) with (90, 0, 0) degrees is Rz(90): x -> y.
  const auto R = euler_to_matrix(torch::tensor({M_PI / 2, 0.0, 0.0}, torch::kFloat64), "ZXY");
  EXPECT_TENSOR_NEAR(torch::mv(R, torch::tensor({1.0, 0.0, 0.0}, torch::kFloat64)),
                     torch::tensor({0.0, 1.0, 0.0}, torch::kFloat64), 1e-15);
  EXPECT_THROW(euler_to_matrix(ang, "XXY"), Error);
  EXPECT_THROW(euler_to_matrix(ang, "XY"), Error);
  EXPECT_THROW(euler_to_matrix(torch::zeros({4, 2}, torch::kFloat64), "XYZ"), Error);
}

TEST(Rotations, MatrixEulerMatrixRoundTripAllOrders) {
  const auto R = random_rotations(2000);
  for (const auto& order : kOrders) {
    const auto ang = matrix_to_euler(R, order);
    EXPECT_EQ(ang.sizes(), (std::vector<int64_t>{2000, 3}));
    {
      SCOPED_TRACE(::testing::Message() << order);
      EXPECT_TENSOR_NEAR(euler_to_matrix(ang, order), R, 1e-12);
    }
    EXPECT_LE(ang.select(1, 1).abs().max().item<double>(), M_PI / 2 + 1e-12) << order;
    EXPECT_LE(ang.abs().max().item<double>(), M_PI + 1e-12) << order;
  }
  // float32 in, float32 out, accurate to float rounding.
  const auto R32 = R.to(torch::kFloat32);
  for (const auto& order : kOrders) {
    const auto ang = matrix_to_euler(R32, order);
    EXPECT_EQ(ang.scalar_type(), torch::kFloat32);
    {
      SCOPED_TRACE(::testing::Message() << order);
      EXPECT_TENSOR_NEAR(euler_to_matrix(ang, order), R32, 2e-6);
    }
  }
}

TEST(Rotations, EulerMatrixEulerRoundTripInPrincipalRange) {
  torch::manual_seed(3);
  const int64_t n = 2000;
  const auto a = (torch::rand({n}, torch::kFloat64) * 2 - 1) * (M_PI - 1e-3);
  const auto b = (torch::rand({n}, torch::kFloat64) * 2 - 1) * (M_PI / 2 - 1e-3);
  const auto c = (torch::rand({n}, torch::kFloat64) * 2 - 1) * (M_PI - 1e-3);
  const auto ang = torch::stack({a, b, c}, 1);
  for (const auto& order : kOrders)
    {
      SCOPED_TRACE(::testing::Message() << order);
      EXPECT_TENSOR_NEAR(matrix_to_euler(euler_to_matrix(ang, order), order), ang, 1e-9);
    }
}

TEST(Rotations, GimbalLockIsHandled) {
  // Middle angle at and near +-90 degrees: the round trip stays exact, the middle angle stays in
  // range, and at exact lock the first angle takes the whole twist (third angle 0).
  const std::vector<double> mids = {M_PI / 2, -M_PI / 2, M_PI / 2 - 1e-7, -M_PI / 2 + 1e-10,
                                    M_PI / 2 - 1e-4};
  for (const auto& order : kOrders) {
    for (double m : mids) {
      const auto ang = torch::tensor({0.7, m, -0.4}, torch::kFloat64);
      const auto R = euler_to_matrix(ang, order);
      const auto back = matrix_to_euler(R, order);
      EXPECT_TRUE(torch::isfinite(back).all().item<bool>()) << order;
      {
        SCOPED_TRACE(::testing::Message() << order << " mid " << m);
        EXPECT_TENSOR_NEAR(euler_to_matrix(back, order), R, 1e-12);
      }
      EXPECT_LE(std::abs(back[1].item<double>()), M_PI / 2 + 1e-12);
      const auto back32 = matrix_to_euler(R.to(torch::kFloat32), order);
      {
        SCOPED_TRACE(::testing::Message() << order << " mid " << m);
        EXPECT_TENSOR_NEAR(euler_to_matrix(back32, order), R, 2e-6);
      }
    }
    const auto locked = matrix_to_euler(euler_to_matrix(torch::tensor({0.7, M_PI / 2, -0.4}, torch::kFloat64), order), order);
    EXPECT_NEAR(locked[2].item<double>(), 0.0, 1e-12) << order;
  }
  // Slightly non-orthonormal input (asin argument beyond 1) gives finite angles.
  const auto R = euler_to_matrix(torch::tensor({0.3, M_PI / 2, 0.2}, torch::kFloat64), "XYZ") * (1 + 1e-9);
  EXPECT_TRUE(torch::isfinite(matrix_to_euler(R, "XYZ")).all().item<bool>());
}

TEST(Rotations, SixDRoundTrip) {
  const auto R = random_rotations(500);
  const auto six = matrix_to_6d(R);
  EXPECT_EQ(six.sizes(), (std::vector<int64_t>{500, 6}));
  EXPECT_TENSOR_NEAR(six.narrow(1, 0, 3), R.select(2, 0), 0.0);  // first column
  EXPECT_TENSOR_NEAR(six.narrow(1, 3, 3), R.select(2, 1), 0.0);  // second column
  EXPECT_TENSOR_NEAR(sixd_to_matrix(six), R, 1e-14);
  const auto R32 = R.to(torch::kFloat32);
  const auto back32 = sixd_to_matrix(matrix_to_6d(R32));
  EXPECT_EQ(back32.scalar_type(), torch::kFloat32);
  EXPECT_TENSOR_NEAR(back32, R32, 1e-6);
}

TEST(Rotations, SixDGivesProperRotationsForAnyInput) {
  torch::manual_seed(11);
  const auto x = torch::randn({3, 4, 6}, torch::kFloat64) * 5;  // far from orthonormal
  const auto R = sixd_to_matrix(x);
  EXPECT_EQ(R.sizes(), (std::vector<int64_t>{3, 4, 3, 3}));
  const auto eye = torch::eye(3, torch::kFloat64).expand({3, 4, 3, 3});
  EXPECT_TENSOR_NEAR(torch::matmul(R.transpose(-1, -2), R), eye, 1e-13);
  EXPECT_TENSOR_NEAR(torch::det(R), torch::ones({3, 4}, torch::kFloat64), 1e-13);
  // The first column is the normalised first 3-vector; the second lies in its plane with a2.
  const auto a1 = x.narrow(-1, 0, 3);
  EXPECT_TENSOR_NEAR(R.select(-1, 0), a1 / a1.norm(2, -1, true), 1e-14);
  const auto a2 = x.narrow(-1, 3, 3);
  EXPECT_GT(((R.select(-1, 1) * a2).sum(-1)).min().item<double>(), 0.0);
  // Degenerate input (zero vectors) stays finite.
  EXPECT_TRUE(torch::isfinite(sixd_to_matrix(torch::zeros({2, 6}, torch::kFloat64))).all().item<bool>());
}

TEST(Rotations, SixDGradientIsFiniteAndCorrect) {
  torch::manual_seed(5);
  const auto W = torch::randn({3, 3}, torch::kFloat64);
  const auto loss_of = [&](const torch::Tensor& x) { return (sixd_to_matrix(x) * W).sum(); };

  // Finite differences on one 6-vector.
  auto x = torch::tensor({0.9, -0.3, 0.2, 0.4, 1.1, -0.5}, torch::kFloat64).requires_grad_(true);
  loss_of(x).backward();
  const auto g = x.grad().clone();
  torch::NoGradGuard no_grad;
  const double h = 1e-6;
  for (int k = 0; k < 6; ++k) {
    auto xp = x.detach().clone(), xm = x.detach().clone();
    xp[k] += h;
    xm[k] -= h;
    const double fd = (loss_of(xp).item<double>() - loss_of(xm).item<double>()) / (2 * h);
    EXPECT_NEAR(g[k].item<double>(), fd, 1e-7) << "component " << k;
  }
}

TEST(Rotations, SixDGradientFiniteOnBatchesAndDegenerateInput) {
  torch::manual_seed(6);
  auto x = torch::randn({16, 6}, torch::kFloat32);
  x[0].zero_();                                  // both vectors zero
  x[1].narrow(0, 3, 3).copy_(x[1].narrow(0, 0, 3) * 2);  // a2 parallel to a1
  x.requires_grad_(true);
  sixd_to_matrix(x).square().mul(torch::arange(9, torch::kFloat32).view({3, 3})).sum().backward();
  ASSERT_TRUE(x.grad().defined());
  EXPECT_TRUE(torch::isfinite(x.grad()).all().item<bool>());
  EXPECT_GT(x.grad().abs().sum().item<double>(), 0.0);
}

}  // namespace
}  // namespace llanim::motion
