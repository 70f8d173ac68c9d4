// The official GENEA 2023 FGD: the torch checkpoint reader (eval/torch_pickle.h), the
// Frechet distance (eval/frechet.h), the encoder and the positions -> FGD pipeline (eval/fgd.h).
#include <caffe2/serialize/inline_container.h>
#include <torch/csrc/jit/serialization/pickle.h>

#include <cmath>
#include <fstream>

#include "core/util/error.h"
#include "core/util/fs.h"
#include "core/util/npy.h"
#include "eval/fgd.h"
#include "eval/fgd_autoencoder.h"
#include "eval/frechet.h"
#include "eval/torch_pickle.h"
#include "tests/test_util.h"

namespace llanim {
namespace {

using eval::PickleValue;
namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------
// Checkpoint fixtures: zip archives written with LibTorch's own PyTorchStreamWriter.

void write_archive(const fs::path& path, const std::vector<std::pair<std::string, std::string>>& records) {
  caffe2::serialize::PyTorchStreamWriter writer(path.string());
  for (const auto& [name, bytes] : records) writer.writeRecord(name, bytes.data(), bytes.size());
  writer.writeEndOfFile();
}

// Pickle building blocks (protocol 2).
std::string u32le(uint32_t n) {
  std::string s(4, '\0');
  for (int i = 0; i < 4; ++i) s[i] = char((n >> (8 * i)) & 0xff);
  return s;
}
std::string str(const std::string& s) { return "X" + u32le(uint32_t(s.size())) + s; }
std::string int1(int v) { return std::string("K") + char(v); }
// _rebuild_tensor_v2(('storage', torch.<type>, key, 'cuda:0', numel), offset, size, stride,
// False, OrderedDict()) for 2-d sizes.
std::string tensor2(const std::string& type, const std::string& key, int numel, int offset,
                    int rows, int cols, int stride0, int stride1) {
  return "ctorch._utils\n_rebuild_tensor_v2\n((" + str("storage") + "ctorch\n" + type + "\n" +
         str(key) + str("cuda:0") + int1(numel) + "tQ" + int1(offset) + int1(rows) + int1(cols) +
         "\x86" + int1(stride0) + int1(stride1) + "\x86" + "\x89" +
         "ccollections\nOrderedDict\n)R" + "tR";
}
std::string floats_bytes(const std::vector<float>& v) {
  return std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(float));
}

// {'n': 30, 'flag': True, 'none': None, 'items': [1, -2, 70000], 'gen_dict': OrderedDict{
//   'w': tensor (2, 3) from storage '0', 'wt': its transpose (a strided view of the same
//   storage)} with BUILD {'_metadata': ...}} -- the layout of the official checkpoint.
std::string fixture_pickle() {
  std::string p = "\x80\x02}q\x07(";  // (no \x00 in a C string literal)
  p += str("n") + int1(30);
  p += str("flag") + "\x88";
  p += str("none") + "N";
  p += str("items") + "](" + int1(1) + "J" + u32le(uint32_t(-2)) + "J" + u32le(70000) + "e";
  p += str("gen_dict") + "ccollections\nOrderedDict\nq\x01)Rq\x02(";
  p += str("w") + tensor2("FloatStorage", "0", 6, 0, 2, 3, 3, 1);
  p += str("wt") + tensor2("FloatStorage", "0", 6, 0, 3, 2, 1, 3);
  p += "u}q\x03" + str("_metadata") + "h\x01)R" + "sb";  // BUILD with {'_metadata': OrderedDict()}
  p += "u.";
  return p;
}

TEST(TorchCheckpoint, ReadsHandWrittenStateDictLikeTheOfficialOne) {
  testing::ScratchDir dir;
  const auto path = dir / "fixture.bin";
  write_archive(path, {{"data.pkl", fixture_pickle()}, {"data/0", floats_bytes({1, 2, 3, 4, 5, 6})}});
  const PickleValue v = eval::read_torch_pickle(path);
  ASSERT_TRUE(v.is_dict());
  EXPECT_EQ(v.at("n").as_int(), 30);
  EXPECT_EQ(v.at("flag").kind, PickleValue::Kind::Bool);
  EXPECT_TRUE(v.at("flag").boolean);
  EXPECT_EQ(v.at("none").kind, PickleValue::Kind::None);
  ASSERT_EQ(v.at("items").items.size(), 3u);
  EXPECT_EQ(v.at("items").items[1]->integer, -2);
  EXPECT_EQ(v.at("items").items[2]->integer, 70000);
  const auto& gen = v.at("gen_dict");
  EXPECT_TRUE(gen.ordered);
  const auto sd = eval::state_dict(gen);
  ASSERT_EQ(sd.size(), 2u);
  const auto w = sd.at("w"), wt = sd.at("wt");
  EXPECT_EQ(w.scalar_type(), torch::kFloat32);
  EXPECT_TRUE(torch::equal(w, torch::arange(1, 7, torch::kFloat32).reshape({2, 3})));
  EXPECT_TRUE(torch::equal(wt, w.t()));
  EXPECT_EQ(v.find("missing"), nullptr);
  EXPECT_THROW(v.at("missing"), Error);
}

TEST(TorchCheckpoint, ReadsLibTorchPickleSave) {
  // torch::pickle_save writes the same zip layout as Python's torch.save.
  testing::ScratchDir dir;
  c10::Dict<std::string, torch::Tensor> d;
  const auto a = torch::randn({4, 5}, torch::kFloat64);
  const auto b = torch::arange(12, torch::kInt64).reshape({3, 4}).t();  // non-contiguous
  const auto c = torch::randn({7}).to(torch::kFloat32);
  d.insert("a", a);
  d.insert("b", b);
  d.insert("c.scalar", torch::tensor(3.5f).reshape({}));
  d.insert("c", c);
  const auto bytes = torch::pickle_save(d);
  const auto path = dir / "saved.pt";
  fs_util::write_file_atomic(path, std::string(bytes.begin(), bytes.end()));
  const auto sd = eval::state_dict(eval::read_torch_pickle(path));
  ASSERT_EQ(sd.size(), 4u);
  EXPECT_TRUE(torch::equal(sd.at("a"), a));
  EXPECT_TRUE(torch::equal(sd.at("b"), b));
  EXPECT_TRUE(torch::equal(sd.at("c"), c));
  EXPECT_EQ(sd.at("c.scalar").dim(), 0);
  EXPECT_EQ(sd.at("c.scalar").item<float>(), 3.5f);
}

TEST(TorchCheckpoint, ReadsOfficialFgdCheckpoint) {
  LLANIM_ASSET_OR_SKIP(path, "genea2023/fgd_autoencoder_30.bin");
  const PickleValue v = eval::read_torch_pickle(path);
  EXPECT_EQ(v.at("pose_dim").as_int(), 168);
  EXPECT_EQ(v.at("n_frames").as_int(), 30);
  const auto sd = eval::state_dict(v.at("gen_dict"));
  EXPECT_EQ(sd.size(), 66u);  // 39 encoder + 27 decoder entries
  const auto& w = sd.at("pose_encoder.net.0.0.weight");
  EXPECT_EQ(w.sizes(), (std::vector<int64_t>{128, 168, 3}));
  EXPECT_EQ(w.scalar_type(), torch::kFloat32);
  // Values read with Python's zipfile + pickle (storages as numpy float32).
  EXPECT_FLOAT_EQ(w[0][0][0].item<float>(), -0.14238669f);
  EXPECT_FLOAT_EQ(w[0][0][2].item<float>(), -0.042220328f);
  EXPECT_FLOAT_EQ(w[127][167][2].item<float>(), -0.21024844f);
  EXPECT_FLOAT_EQ(sd.at("pose_encoder.out_net.4.running_var")[1].item<float>(), 38.522034f);
  const auto& nbt = sd.at("pose_encoder.net.0.1.num_batches_tracked");
  EXPECT_EQ(nbt.scalar_type(), torch::kInt64);
  EXPECT_EQ(nbt.dim(), 0);
  EXPECT_EQ(nbt.item<int64_t>(), 105600);
}

void expect_error(const fs::path& path, const std::string& needle) {
  try {
    eval::read_torch_pickle(path);
    ADD_FAILURE() << "no error for " << path;
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path.string()), std::string::npos) << msg;
    EXPECT_NE(msg.find(needle), std::string::npos) << msg;
  }
}

TEST(TorchCheckpoint, ErrorsNameTheFileAndTheProblem) {
  testing::ScratchDir dir;
  expect_error(dir / "absent.bin", "cannot open");

  fs_util::write_file_atomic(dir / "text.bin", "this is not a zip archive\n");
  expect_error(dir / "text.bin", "not a torch zip checkpoint");

  write_archive(dir / "nopkl.bin", {{"other", "x"}});
  expect_error(dir / "nopkl.bin", "no data.pkl");

  write_archive(dir / "short.bin", {{"data.pkl", fixture_pickle()}, {"data/0", floats_bytes({1, 2, 3})}});
  expect_error(dir / "short.bin", "record data/0 is truncated");

  write_archive(dir / "nostorage.bin", {{"data.pkl", fixture_pickle()}});
  expect_error(dir / "nostorage.bin", "missing storage record data/0");

  // BINFLOAT is read, SHORT_BINUNICODE (protocol 4) is not.
  write_archive(dir / "opcode.bin", {{"data.pkl", std::string("\x80\x02}\x8c\x01k") + int1(1) + "s."}});
  expect_error(dir / "opcode.bin", "unsupported pickle opcode SHORT_BINUNICODE (0x8c)");

  write_archive(dir / "global.bin", {{"data.pkl", "\x80\x02" "cos\nsystem\n" + str("ls") + "\x85R."}});
  expect_error(dir / "global.bin", "unsupported global os.system");

  write_archive(dir / "trunc.bin", {{"data.pkl", "\x80\x02}" + str("key").substr(0, 6)}});
  expect_error(dir / "trunc.bin", "truncated pickle");
}

// Crafted pickles that used to crash the reader or make it allocate far beyond the file: each is
// now a one-line error naming the file (docs/formats.md "Torch checkpoints").
TEST(TorchCheckpoint, CraftedStructuresAreBoundedErrors) {
  testing::ScratchDir dir;
  // 1,000,000 nested 1-tuples: destroying (or printing) such a value recursed once per level.
  write_archive(dir / "deep.bin", {{"data.pkl", "\x80\x02N" + std::string(1000000, '\x85') + "."}});
  expect_error(dir / "deep.bin", "nested more than 200 deep");
  // A list that contains itself (memo PUT, GET, APPEND): printing it recursed for ever.
  write_archive(dir / "self.bin", {{"data.pkl", std::string("\x80\x02]q\x00" "h\x00" "a.", 9)}});
  expect_error(dir / "self.bin", "contains itself");
  // A list changed after it went into another one (the only way to build a longer cycle).
  write_archive(dir / "sealed.bin", {{"data.pkl", std::string("\x80\x02]q\x00]q\x01" "h\x00" "a" "h\x00" "Na.", 16)}});
  expect_error(dir / "sealed.bin", "already inside another value");
  // A zero stride that expands a 6-float storage into 200 x 3 copies (the fuzzed 10 GB case).
  write_archive(dir / "stride0.bin",
                {{"data.pkl", "\x80\x02" + tensor2("FloatStorage", "0", 6, 0, 200, 3, 0, 1) + "."},
                 {"data/0", floats_bytes({1, 2, 3, 4, 5, 6})}});
  expect_error(dir / "stride0.bin", "zero or overlapping strides");
  // A storage claiming more elements than its record holds, so large its byte count overflows.
  write_archive(dir / "huge.bin",
                {{"data.pkl", "\x80\x02" "ctorch._utils\n_rebuild_tensor_v2\n((" + str("storage") + "ctorch\nFloatStorage\n" +
                                  str("0") + str("cpu") + "\x8a\x08" + std::string("\xff\xff\xff\xff\xff\xff\xff\x3f", 8) +
                                  "tQ" + int1(0) + int1(1) + "\x85" + int1(1) + "\x85\x89" "ccollections\nOrderedDict\n)RtR."},
                 {"data/0", floats_bytes({1, 2, 3})}});
  expect_error(dir / "huge.bin", "is truncated");
  // Error messages stay one short line even for a huge value.
  std::string big = "\x80\x02](";
  for (int i = 0; i < 20000; ++i) big += str("a long string in a long list");
  big += "eQ.";
  write_archive(dir / "bigrepr.bin", {{"data.pkl", big}});
  try {
    eval::read_torch_pickle(dir / "bigrepr.bin");
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_LT(std::string(e.what()).size(), 600u) << e.what();
    EXPECT_NE(std::string(e.what()).find("persistent id"), std::string::npos) << e.what();
  }
}

// The header numbers of an FGD checkpoint are checked against its own tensors before the network
// is built: n_frames = 10^11 asked for a 150 GB linear layer.
TEST(TorchCheckpoint, FgdHeaderNumbersAreBoundedByTheStateDict) {
  testing::ScratchDir dir;
  const auto save = [&](int64_t pose_dim, int64_t n_frames, const fs::path& path) {
    c10::Dict<std::string, torch::Tensor> gen;
    gen.insert("pose_encoder.net.0.0.weight", torch::zeros({128, 168, 3}));
    gen.insert("pose_encoder.out_net.0.weight", torch::zeros({256, 32 * eval::FgdEncoderImpl::conv_output_frames(30)}));
    c10::impl::GenericDict d(c10::StringType::get(), c10::AnyType::get());
    d.insert("pose_dim", pose_dim);
    d.insert("n_frames", n_frames);
    d.insert("gen_dict", gen);
    const auto bytes = torch::pickle_save(d);
    fs_util::write_file_atomic(path, std::string(bytes.begin(), bytes.end()));
  };
  const auto error = [&](const fs::path& path) {
    try {
      eval::load_fgd_autoencoder(path);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  save(168, 100000000000, dir / "frames.bin");
  std::string e = error(dir / "frames.bin");
  EXPECT_NE(e.find("frames.bin: gen_dict: pose_encoder.out_net.0.weight has shape [256, 320], but n_frames 100000000000"),
            std::string::npos) << e;
  save(1000000000, 30, dir / "dims.bin");
  e = error(dir / "dims.bin");
  EXPECT_NE(e.find("dims.bin: gen_dict: pose_encoder.net.0.0.weight has shape [128, 168, 3], but pose_dim 1000000000"),
            std::string::npos) << e;
  save(168, 2, dir / "small.bin");
  EXPECT_NE(error(dir / "small.bin").find("too small for the conv stack"), std::string::npos);
}

// ---------------------------------------------------------------------------------------------
// Frechet distance.

// The sets of /tmp reference script: x[i][j] = sin(0.7 i + 1.3 j) + 0.1 j cos(0.3 i) (50 x 6),
// y[i][j] = cos(0.5 i + 0.9 j) (1 + 0.2 j) + 0.3 (40 x 6).
std::pair<torch::Tensor, torch::Tensor> reference_sets() {
  auto x = torch::empty({50, 6}, torch::kFloat64), y = torch::empty({40, 6}, torch::kFloat64);
  for (int i = 0; i < 50; ++i)
    for (int j = 0; j < 6; ++j) x[i][j] = std::sin(0.7 * i + 1.3 * j) + 0.1 * j * std::cos(0.3 * i);
  for (int i = 0; i < 40; ++i)
    for (int j = 0; j < 6; ++j) y[i][j] = std::cos(0.5 * i + 0.9 * j) * (1 + 0.2 * j) + 0.3;
  return {x, y};
}

TEST(Frechet, MatchesScipyReference) {
  // Debian python3: the official calculate_frechet_distance (scipy.linalg.sqrtm of S1 S2,
  // np.cov) gives 3.393288307777312 for (x, y) and 3.3932882683963808 for (y, x): scipy's
  // sqrtm is itself only good to ~1e-8 here.
  const auto [x, y] = reference_sets();
  EXPECT_NEAR(eval::frechet_distance(x, y), 3.393288307777312, 1e-6);
  EXPECT_NEAR(eval::frechet_distance(y, x), 3.393288307777312, 1e-6);
}

TEST(Frechet, IdenticalSetsGiveZero) {
  torch::manual_seed(3);
  const auto x = torch::randn({200, 8}, torch::kFloat64);
  EXPECT_NEAR(eval::frechet_distance(x, x), 0.0, 1e-9);
  const auto s = eval::gaussian_stats(x);
  EXPECT_NEAR(eval::frechet_distance(s.mean, s.covariance, s.mean, s.covariance), 0.0, 1e-9);
}

TEST(Frechet, ShiftedMeanGivesSquaredShift) {
  torch::manual_seed(4);
  const auto x = torch::randn({100, 5}, torch::kFloat64) * torch::tensor({1.0, 2.0, 0.5, 3.0, 1.5}, torch::kFloat64);
  const auto shift = torch::tensor({0.5, -1.0, 2.0, 0.0, 0.25}, torch::kFloat64);
  const double expected = shift.dot(shift).item<double>();
  EXPECT_NEAR(eval::frechet_distance(x, x + shift), expected, 1e-9 * expected);
}

TEST(Frechet, DiagonalCovariancesClosedForm) {
  const auto mu1 = torch::tensor({0.0, 1.0, 2.0, -1.0}, torch::kFloat64);
  const auto mu2 = torch::tensor({0.5, 1.0, 0.0, -1.0}, torch::kFloat64);
  const auto v1 = torch::tensor({1.0, 4.0, 0.25, 9.0}, torch::kFloat64);
  const auto v2 = torch::tensor({4.0, 1.0, 1.0, 0.0}, torch::kFloat64);  // one zero variance
  // |mu1 - mu2|^2 + sum (sqrt v1 - sqrt v2)^2 = 4.25 + (1 + 1 + 0.25 + 9)
  EXPECT_NEAR(eval::frechet_distance(mu1, torch::diag(v1), mu2, torch::diag(v2)), 4.25 + 11.25, 1e-12);
}

TEST(Frechet, RankDeficientAndIllConditionedStayFinite) {
  torch::manual_seed(5);
  // Fewer samples than dimensions: both covariances are singular (rank 4 and 6 in 20-d).
  const auto x = torch::randn({5, 20}, torch::kFloat64);
  const auto y = torch::randn({7, 20}, torch::kFloat64) * 2.0 + 0.5;
  const double low_rank = eval::frechet_distance(x, y);
  EXPECT_TRUE(std::isfinite(low_rank));
  EXPECT_GT(low_rank, 0.0);
  // The low-rank sample path and the covariance path agree.
  const auto a = eval::gaussian_stats(x), b = eval::gaussian_stats(y);
  const double via_cov = eval::frechet_distance(a.mean, a.covariance, b.mean, b.covariance);
  EXPECT_NEAR(low_rank, via_cov, 1e-9 * low_rank);
  EXPECT_NEAR(eval::frechet_distance(x, x), 0.0, 1e-9);
  // Eigenvalues from 1e3 down to 1e-14 (and an exact 0): a set against itself is still 0.
  const auto q = std::get<0>(torch::linalg_qr(torch::randn({12, 12}, torch::kFloat64)));
  auto w = torch::pow(10.0, torch::linspace(3, -14, 12, torch::kFloat64));
  w[11] = 0.0;
  const auto s = torch::mm(q * w.unsqueeze(0), q.t());
  const auto mu = torch::zeros({12}, torch::kFloat64);
  const double self = eval::frechet_distance(mu, s, mu, s);
  EXPECT_TRUE(std::isfinite(self));
  EXPECT_GE(self, 0.0);
  EXPECT_LT(self, 1e-9 * s.trace().item<double>());
  const double other = eval::frechet_distance(mu, s, mu, s * 4.0);  // sqrt scale 2: Tr S
  EXPECT_NEAR(other, s.trace().item<double>(), 1e-9 * s.trace().item<double>());
}

TEST(Frechet, ShapeErrors) {
  const auto x = torch::randn({10, 3}, torch::kFloat64);
  EXPECT_THROW(eval::frechet_distance(x, torch::randn({10, 4}, torch::kFloat64)), Error);
  EXPECT_THROW(eval::frechet_distance(x, torch::randn({1, 3}, torch::kFloat64)), Error);
  EXPECT_THROW(eval::frechet_distance(torch::zeros({3}), torch::eye(3), torch::zeros({2}), torch::eye(3)), Error);
}

// ---------------------------------------------------------------------------------------------
// The official FGD pipeline.

TEST(Fgd, JointTable) {
  const auto& joints = eval::genea2023_fgd_joints();
  ASSERT_EQ(joints.size(), 56u);
  EXPECT_STREQ(joints.front().name, "body_world");
  EXPECT_STREQ(joints[1].name, "b_root");
  EXPECT_STREQ(joints.back().name, "b_head");
  const auto mean = eval::genea2023_fgd_mean(), std = eval::genea2023_fgd_std();
  ASSERT_EQ(mean.numel(), 168);
  EXPECT_DOUBLE_EQ(mean[4].item<double>(), 183.03570635799917);  // b_root y
  EXPECT_GT(std.min().item<double>(), 0.5);
}

TEST(Fgd, ChunksFollowTheOfficialRange) {
  // range(0, F - 30, 15): the chunk ending at the last frame is never taken.
  for (auto [frames, count] : std::vector<std::pair<int, int>>{{30, 0}, {31, 1}, {45, 1}, {46, 2}, {300, 18}})
    EXPECT_EQ(eval::fgd_chunks(torch::zeros({frames, 168}, torch::kFloat64)).size(0), count) << frames;
  const auto pos = torch::randn({80, 56, 3}, torch::kFloat64) * 10;
  const auto chunks = eval::fgd_chunks(pos);
  ASSERT_EQ(chunks.sizes(), (std::vector<int64_t>{4, 30, 168}));
  const auto normalised = (pos.reshape({80, 168}) - eval::genea2023_fgd_mean()) / eval::genea2023_fgd_std();
  EXPECT_TENSOR_NEAR(chunks[2], normalised.slice(0, 30, 60), 1e-12);
  EXPECT_THROW(eval::fgd_chunks(torch::zeros({40, 165})), Error);
}

TEST(Fgd, OfficialEncoderReproducesNumpyLatents) {
  LLANIM_ASSET_OR_SKIP(ckpt, "genea2023/fgd_autoencoder_30.bin");
  LLANIM_ASSET_OR_SKIP(positions, "genea2023/fgd_reference/real/v0.positions.npy");
  const eval::FgdEvaluator fgd(ckpt);
  const auto chunks = eval::fgd_chunks(npy::load(positions));
  ASSERT_EQ(chunks.size(0), 18);
  const auto lat = fgd.latents(chunks);
  ASSERT_EQ(lat.sizes(), (std::vector<int64_t>{18, 32}));
  // A float64 numpy re-implementation of EmbeddingNet's encoder (weights read with zipfile +
  // pickle, conv as explicit sums, BatchNorm with running statistics, eps 1e-5) on the same
  // float32-rounded chunks. Latents are of order 10-50; the encoder here runs in float32.
  const auto ref = [](std::vector<double> v) { return torch::tensor(v, torch::kFloat64); };
  EXPECT_TENSOR_NEAR(lat[0].slice(0, 0, 4),
                     ref({12.490482120209176, 9.992706875890546, -14.376636051132841, -2.274199082585242}), 2e-3);
  EXPECT_TENSOR_NEAR(lat[17].slice(0, 0, 4),
                     ref({12.068138521823196, 11.122032565554461, -19.30957442673478, 1.2579347437946327}), 2e-3);
  EXPECT_TENSOR_NEAR(lat.mean(0).slice(0, 0, 4),
                     ref({12.5613673526095, 10.817519732105303, -16.651427375701335, -0.993978175173699}), 2e-3);
  EXPECT_NEAR(lat.abs().max().item<double>(), 54.418846767618895, 2e-3);
}

TEST(Fgd, CheckpointKeysMapByNameAndMismatchesAreErrors) {
  eval::FgdAutoencoder model(168, 30);
  std::map<std::string, torch::Tensor> sd;
  for (const auto& p : model->named_parameters()) sd[p.key()] = p.value().detach().clone();
  for (const auto& b : model->named_buffers()) sd[b.key()] = b.value().detach().clone();
  EXPECT_EQ(sd.size(), 39u);  // as many as the official checkpoint's encoder entries
  EXPECT_TRUE(sd.count("pose_encoder.out_net.6.bias"));
  sd["decoder.net.7.bias"] = torch::zeros({168});
  EXPECT_NO_THROW(eval::load_state_dict(*model, sd, "sd", "decoder."));
  EXPECT_THROW(eval::load_state_dict(*model, sd, "sd"), Error);  // decoder key not ignored
  sd["pose_encoder.net.3.bias"] = torch::zeros({31});
  EXPECT_THROW(eval::load_state_dict(*model, sd, "sd", "decoder."), Error);
  sd.erase("pose_encoder.net.3.bias");
  EXPECT_THROW(eval::load_state_dict(*model, sd, "sd", "decoder."), Error);
}

TEST(Fgd, PositionsPipelineIsConsistent) {
  LLANIM_ASSET_OR_SKIP(ckpt, "genea2023/fgd_autoencoder_30.bin");
  LLANIM_ASSET_OR_SKIP(positions, "genea2023/fgd_reference/real/v0.positions.npy");
  const eval::FgdEvaluator fgd(ckpt);
  const auto v0 = npy::load(positions);
  // A clip against itself: 0 in both spaces.
  const auto same = fgd.compare_positions({v0}, {v0});
  EXPECT_EQ(same.chunks_real, 18);
  EXPECT_NEAR(same.fgd, 0.0, 1e-6);
  EXPECT_NEAR(same.fgd_raw_space, 0.0, 1e-6);
  // Positions moved by 5 cm along x: positive, and equal to the latent Frechet distance
  // computed by hand.
  auto moved = v0.clone().reshape({300, 56, 3});
  moved.select(2, 0).add_(5.0);
  const auto r = fgd.compare_positions({v0}, {moved});
  EXPECT_GT(r.fgd, 0.1);
  EXPECT_GT(r.fgd_raw_space, 0.1);
  const double by_hand = eval::frechet_distance(fgd.latents(eval::fgd_chunks(moved)),
                                                fgd.latents(eval::fgd_chunks(v0)));
  EXPECT_NEAR(r.fgd, by_hand, 1e-9 * by_hand);
  EXPECT_THROW(fgd.compare_positions({v0.slice(0, 0, 40)}, {v0}), Error);  // 1 chunk only
}

TEST(Fgd, BvhPositionsMatchPymo) {
  LLANIM_ASSET_OR_SKIP(bvh, "genea2023/fgd_reference/real/v0.bvh");
  LLANIM_ASSET_OR_SKIP(positions, "genea2023/fgd_reference/real/v0.positions.npy");
  // v0.positions.npy: pymo's MocapParameterizer('position') on the same file (float64).
  EXPECT_TENSOR_NEAR(eval::fgd_positions_from_bvh(bvh), npy::load(positions), 1e-6);
}

TEST(Fgd, ReproducesOfficialPipelineOnReferenceClips) {
  LLANIM_ASSET_OR_SKIP(ckpt, "genea2023/fgd_autoencoder_30.bin");
  LLANIM_ASSET_OR_SKIP(ref, "genea2023/fgd_reference");
  // expected.json: the official Python pipeline (pymo, the checkpoint, scipy sqrtm) on
  // real/*.bvh vs generated/*.bvh.
  const eval::FgdEvaluator fgd(ckpt);
  const auto r = fgd.compare_bvh_dirs(ref / "real", ref / "generated");
  EXPECT_EQ(r.chunks_real, 36);
  EXPECT_EQ(r.chunks_generated, 36);
  EXPECT_NEAR(r.fgd, 17.53055371482415, 1e-3 * 17.53055371482415);
  EXPECT_NEAR(r.fgd_raw_space, 2148.0556658256737, 1e-3 * 2148.0556658256737);
}

TEST(Fgd, BvhErrorsNameTheDirectory) {
  LLANIM_ASSET_OR_SKIP(ckpt, "genea2023/fgd_autoencoder_30.bin");
  testing::ScratchDir dir;
  const eval::FgdEvaluator fgd(ckpt);
  try {
    fgd.compare_bvh_dirs(dir.path(), dir.path());
    ADD_FAILURE() << "no error for an empty directory";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no .bvh files"), std::string::npos) << e.what();
  }
}

TEST(Fgd, CommandPrintsTheReferenceFgd) {
  LLANIM_ASSET_OR_SKIP(ckpt, "genea2023/fgd_autoencoder_30.bin");
  LLANIM_ASSET_OR_SKIP(ref, "genea2023/fgd_reference");
  const auto r = testing::run_llanim("--threads 1 fgd --real " + (ref / "real").string() + " --generated " +
                                     (ref / "generated").string() + " --checkpoint " + ckpt.string());
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("fgd            17.53"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("36 real (2 files), 36 generated (2 files)"), std::string::npos) << r.output;
  const auto bad = testing::run_llanim("fgd --real /nonexistent --generated " +
                                       (ref / "generated").string() + " --checkpoint " + ckpt.string());
  EXPECT_NE(bad.status, 0);
  EXPECT_NE(bad.output.find("/nonexistent: not a directory"), std::string::npos) << bad.output;
}

}  // namespace
}  // namespace llanim
