// .npy round trips and error messages (core/util/npy.h).
#include <fstream>

#include "core/util/error.h"
#include "core/util/fs.h"
#include "core/util/npy.h"
#include "tests/test_util.h"

namespace llanim {
namespace {

TEST(Npy, RoundTripDtypesAndShapes) {
  testing::ScratchDir dir;
  for (auto dtype : {torch::kFloat16, torch::kFloat32, torch::kFloat64, torch::kInt64, torch::kInt32}) {
    for (auto shape : std::vector<std::vector<int64_t>>{{}, {5}, {3, 4}, {2, 3, 4}, {0, 7}}) {
      auto t = (torch::randn(shape) * 10).to(dtype);
      const auto p = dir / "x.npy";
      npy::save(p, t);
      auto back = npy::load(p);
      ASSERT_EQ(back.scalar_type(), t.scalar_type());
      ASSERT_EQ(back.sizes(), t.sizes());
      EXPECT_TRUE(torch::equal(back, t));
    }
  }
}

TEST(Npy, HeaderIsNumpyCompatible) {
  const auto bytes = npy::serialize(torch::zeros({3}, torch::kFloat32));
  EXPECT_EQ(bytes.substr(0, 6), "\x93NUMPY");
  EXPECT_NE(bytes.find("'shape': (3,)"), std::string::npos);
  EXPECT_EQ((bytes.size() - 12) % 64, 0u);  // data 64-byte aligned
}

TEST(Npy, ReadsTheReferencePositions) {
  LLANIM_ASSET_OR_SKIP(p, "genea2023/fgd_reference/real/v0.positions.npy");
  auto t = npy::load(p);
  EXPECT_EQ(t.scalar_type(), torch::kFloat64);
  EXPECT_EQ(t.sizes(), (std::vector<int64_t>{300, 168}));
  EXPECT_NEAR(t[0][0].item<double>(), 0.359265, 1e-5);
}

TEST(Npy, TruncatedAndBadFilesAreClearErrors) {
  testing::ScratchDir dir;
  auto bytes = npy::serialize(torch::ones({10, 10}));
  fs_util::write_file_atomic(dir / "t.npy", bytes.substr(0, bytes.size() - 8));
  try {
    npy::load(dir / "t.npy");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("t.npy: truncated .npy data"), std::string::npos) << e.what();
  }
  fs_util::write_file_atomic(dir / "b.npy", "hello world");
  EXPECT_THROW(npy::load(dir / "b.npy"), Error);
  // A shape whose product overflows int64 (it wrapped into a small count, or reached c10's
  // "Storage size calculation overflowed"), and one far beyond the bytes there.
  for (const std::string shape : {"(4294967296, 4294967296, 16)", "(100000000000, 1000)"}) {
    std::string h = "{'descr': '<f4', 'fortran_order': False, 'shape': " + shape + ", }";
    h += std::string(63 - (10 + h.size()) % 64, ' ') + "\n";
    const std::string magic = std::string("\x93NUMPY\x01\x00", 8) + char(h.size() & 0xff) + char(h.size() >> 8);
    fs_util::write_file_atomic(dir / "huge.npy", magic + h + std::string(64, '\0'));
    try {
      npy::load(dir / "huge.npy");
      ADD_FAILURE() << shape;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("huge.npy: truncated .npy data: the shape"), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(npy::load(dir / "missing.npy"), Error);
}

TEST(Fs, AtomicWriteLeavesNoTemporary) {
  testing::ScratchDir dir;
  fs_util::write_file_atomic(dir / "sub" / "a.txt", "abc");
  EXPECT_EQ(fs_util::read_file(dir / "sub" / "a.txt"), "abc");
  int n = 0;
  for (auto& e : std::filesystem::directory_iterator(dir / "sub")) (void)e, ++n;
  EXPECT_EQ(n, 1);
  EXPECT_THROW(fs_util::produce_atomic(dir / "b.txt", [](const auto& tmp) {
    fs_util::write_file_atomic(tmp, "partial");
    throw Error("boom");
  }), Error);
  EXPECT_FALSE(std::filesystem::exists(dir / "b.txt"));
  n = 0;
  for (auto& e : std::filesystem::directory_iterator(dir.path())) (void)e, ++n;
  EXPECT_EQ(n, 1);
  EXPECT_EQ(fs_util::hash_bytes("abc"), fs_util::hash_file(dir / "sub" / "a.txt"));
}

}  // namespace
}  // namespace llanim
