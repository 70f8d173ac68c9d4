// Parity with the authors' released code (JonathanPWindle/UEA-DH-GENEA23), checked against the
// numbers their code printed (tests/fixtures/uea_parity/, made by scripts/reference_parity.py;
// docs/method.md "Profiles and departures"): with the authors' profile's switches llanim's model
// gives their outputs, memories and attention masks over five windows (memory carried, one
// stream's memory zeroed at a clip change) for each input they take; the cross variant's fusion
// equals the paper's formula in both readings; the loss gives every term of their
// GeometricKinetic; the stream iterator yields their segments in their order; the min-max and
// standard normalisers equal scikit-learn's; punctuation is stripped as their word features do.
#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <set>

#include <nlohmann/json.hpp>

#include "core/model/feature_fusion.h"
#include "core/model/gesture_model.h"
#include "core/model/relative_attention.h"
#include "core/motion/bvh.h"
#include "core/motion/normalizer.h"
#include "core/motion/pose.h"
#include "core/util/json_file.h"
#include "core/util/npy.h"
#include "data/tsv.h"
#include "tests/test_util.h"
#include "train/loss.h"
#include "train/stream_iterator.h"
#include "train/training_data.h"

namespace llanim {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

fs::path fixture(const std::string& rel) { return fs::path(LLANIM_SOURCE_DIR) / "tests" / "fixtures" / "uea_parity" / rel; }
torch::Tensor npy_of(const std::string& rel) { return npy::load(fixture(rel)); }

// ---- Model ----

// Their parameter names (state_dict keys) -> llanim's, with the input projection's columns
// reordered from their [speaker, audio, text] to llanim's [audio, text, speaker].
std::map<std::string, torch::Tensor> map_weights(const fs::path& dir, const json& cfg, const model::ModelConfig& m) {
  std::map<std::string, torch::Tensor> out;
  const json listing = read_json_file(dir / "weights.json");
  const int64_t S = cfg["speaker_emb_size"], A = m.uses_audio() ? m.audio_dim : 0, T = m.uses_text() ? m.text_dim : 0;
  const std::string projection = m.variant == model::Variant::Concat  ? "fusion.joint_projection"
                                 : m.variant == model::Variant::Audio ? "fusion.audio_projection"
                                                                      : "fusion.text_projection";
  const auto rename = [](std::string k) {
    const auto swap = [&](const std::string& from, const std::string& to) {
      if (const auto p = k.find(from); p != std::string::npos) k.replace(p, from.size(), to);
    };
    swap("encoder_layers.", "transformer.self_layers.");
    swap("decoder_layers.", "transformer.cross_layers.");
    swap(".dec_attn.", ".attention.");
    swap(".pos_ff.CoreNet.0.", ".feed_forward.linear1.");
    swap(".pos_ff.CoreNet.3.", ".feed_forward.linear2.");
    swap(".pos_ff.layer_norm.", ".feed_forward.layer_norm.");
    if (k == "r_w_bias" || k == "r_r_bias") k = "transformer." + k;
    if (k.rfind("decoder.", 0) == 0) k = "head." + k.substr(8);
    return k;
  };
  for (const auto& [key, info] : listing.items()) {
    if (!info.value("exported", true) || !info.value("used_in_forward", true)) continue;
    torch::Tensor w = npy::load(dir / "weights" / (key + ".npy"));
    if (key == "feature_embedding.weight") {
      w = torch::cat({w.narrow(1, S, A + T), w.narrow(1, 0, S)}, 1);
      out[projection + ".weight"] = w;
    } else if (key == "feature_embedding.bias") {
      out[projection + ".bias"] = w;
    } else if (key != "pos_emb.inv_freq") {
      out[rename(key)] = w;
    }
  }
  return out;
}

void assign(torch::nn::Module& net, const std::map<std::string, torch::Tensor>& w) {
  torch::NoGradGuard no_grad;
  std::set<std::string> seen;
  for (auto& p : net.named_parameters()) {
    const auto it = w.find(p.key());
    ASSERT_NE(it, w.end()) << "no weight of theirs for " << p.key();
    ASSERT_EQ(it->second.sizes(), p.value().sizes()) << p.key();
    p.value().copy_(it->second);
    seen.insert(p.key());
  }
  for (const auto& kv : w) EXPECT_TRUE(seen.count(kv.first)) << "their weight " << kv.first << " has no place in llanim";
}

void check_model_case(const std::string& name, model::Variant variant, bool kv_cache) {
  SCOPED_TRACE(name + (kv_cache ? " (key/value cache)" : ""));
  const fs::path dir = fixture("model/" + name);
  const json cfg = read_json_file(dir / "config.json");
  const json windows = read_json_file(dir / "windows.json");
  model::ModelConfig m;
  m.variant = variant;
  m.audio_dim = cfg.value("audio_embedding_size", int64_t{0});
  m.text_dim = cfg.value("text_embedding_size", int64_t{0});
  m.pose_dim = cfg["pose_size"];
  m.n_speakers = cfg["num_speaker"];
  m.speaker_dim = cfg["speaker_emb_size"];
  m.d_model = cfg["d_model"];
  m.n_head = cfg["n_head"];
  m.d_head = cfg["d_head"];
  m.d_inner = cfg["d_inner"];
  m.n_self_layers = cfg["n_encoder_layer"];
  m.n_cross_layers = cfg["n_decoder_layer"];
  m.seg_len = cfg["seq_length"];
  m.mem_len = cfg["mem_len"];
  m.attention_span = model::ModelConfig::AttentionSpan::SameLength;   // the authors' mask
  m.cross_memory = model::ModelConfig::CrossMemory::Main;
  model::GestureModel net(m);
  net->to(torch::kFloat64);   // before the weights go in: they are float64
  assign(*net, map_weights(dir, cfg, m));
  if (::testing::Test::HasFatalFailure()) return;
  net->eval();
  std::optional<torch::NoGradGuard> no_grad;
  if (kv_cache) no_grad.emplace();   // eval without gradient: the inference path with cached keys/values

  const auto audio = npy_of("model/" + name + "/inputs_audio.npy"), text = npy_of("model/" + name + "/inputs_text.npy");
  const auto inter_audio = npy_of("model/" + name + "/inputs_inter_audio.npy");
  const auto inter_text = npy_of("model/" + name + "/inputs_inter_text.npy");
  const auto speaker = npy_of("model/" + name + "/inputs_speaker.npy"), inter_speaker = npy_of("model/" + name + "/inputs_inter_speaker.npy");
  const auto outputs = npy_of("model/" + name + "/outputs.npy");
  const int64_t K = outputs.size(0), B = outputs.size(1), W = outputs.size(2);
  model::Memory mem;
  for (int64_t k = 0; k < K; ++k) {
    SCOPED_TRACE("window " + std::to_string(k));
    for (int64_t s : windows["windows"][k]["zeroed_streams_before_call"].get<std::vector<int64_t>>()) {
      for (auto& h : mem.hidden) h = h.clone(), h[s].zero_();
      mem.kv.clear();
    }
    const int64_t mlen = mem.length();
    // Their mask (True = masked) against llanim's visibility for the same key positions.
    const auto their_mask = npy_of("model/" + name + "/w" + std::to_string(k) + "_mask.npy");
    const auto zeros = torch::zeros({1, mlen + W}, torch::kInt64);
    const auto ours = model::attention_mask(zeros.narrow(1, mlen, W), zeros, m.attention_window())[0];
    EXPECT_TRUE(torch::equal(ours, their_mask.logical_not())) << "mask of window " << k;
    const auto in = [&](const torch::Tensor& a, const torch::Tensor& t, const torch::Tensor& spk) {
      model::SpeakerInputs x;
      if (m.uses_audio()) x.audio = a[k];
      if (m.uses_text()) x.text = t[k];
      x.speaker = spk[k].squeeze(-1).to(torch::kInt64);
      return x;
    };
    auto out = net->forward(in(audio, text, speaker), in(inter_audio, inter_text, inter_speaker),
                            torch::zeros({B, W}, torch::kInt64), mem);
    EXPECT_LE(testing::max_abs_diff(out.pose, outputs[k]), 1e-9);
    // Their memory list, (entries, M, B, d): 0 .. n_enc - 1 feed the self layers, n_enc .. the
    // cross layers; the last entry is never read.
    const auto theirs = npy_of("model/" + name + "/w" + std::to_string(k) + "_mems_out.npy");
    ASSERT_EQ(static_cast<int64_t>(out.memory.hidden.size()), m.n_layers());
    for (int64_t l = 0; l < m.n_layers(); ++l)
      EXPECT_LE(testing::max_abs_diff(out.memory.hidden[l], theirs[l].permute({1, 0, 2})), 1e-9) << "memory entry " << l;
    mem = out.memory;
  }
}

TEST(ReferenceParity, ModelOutputsMemoriesAndMasksEqualTheAuthors) {
  for (bool cache : {false, true}) {
    check_model_case("concat", model::Variant::Concat, cache);
    check_model_case("audio", model::Variant::Audio, cache);
    check_model_case("text", model::Variant::Text, cache);
  }
}

// ---- The cross variant's fusion: the paper's formula, both readings ----

TEST(ReferenceParity, CrossFusionEqualsThePapersFormula) {
  const auto audio = npy_of("cross/audio.npy"), text = npy_of("cross/text.npy"), spk = npy_of("cross/speaker_emb.npy");
  model::ModelConfig m;
  m.variant = model::Variant::Cross;
  m.audio_dim = audio.size(2);
  m.text_dim = text.size(2);
  m.speaker_dim = spk.size(2);
  m.d_model = npy_of("cross/W_a.npy").size(0);
  const auto clips = torch::zeros({audio.size(0), audio.size(1)}, torch::kInt64);
  const auto run = [&](model::ModelConfig::FusionAxis axis, bool causal) {
    m.fusion_axis = axis;
    m.fusion_causal = causal;
    model::FeatureFusion f(m);
    torch::NoGradGuard no_grad;
    f->to(torch::kFloat64);
    f->audio_projection->weight.copy_(npy_of("cross/W_a.npy"));
    f->audio_projection->bias.copy_(npy_of("cross/b_a.npy"));
    f->text_projection->weight.copy_(npy_of("cross/W_t.npy"));
    f->text_projection->bias.copy_(npy_of("cross/b_t.npy"));
    return f->forward(audio, text, spk, clips);
  };
  using Axis = model::ModelConfig::FusionAxis;
  EXPECT_LE(testing::max_abs_diff(run(Axis::Time, false), npy_of("cross/out_frames.npy")), 1e-12);
  EXPECT_LE(testing::max_abs_diff(run(Axis::Time, true), npy_of("cross/out_frames_causal.npy")), 1e-12);
  EXPECT_LE(testing::max_abs_diff(run(Axis::Feature, false), npy_of("cross/out_feature_dim.npy")), 1e-12);
}

// ---- Loss ----

TEST(ReferenceParity, LossTermsEqualTheAuthorsGeometricKinetic) {
  LLANIM_ASSET_OR_SKIP(header, "genea2023/skeleton_header.bvh");
  const motion::Skeleton sk = motion::read_bvh_skeleton(header);
  const auto layout = motion::PoseLayout::from(sk);
  const auto norm = motion::Normalizer::from(motion::Normalizer::Kind::MinMax, npy_of("loss/normalizer_center.npy"),
                                             npy_of("loss/normalizer_scale.npy"));
  train::LossWeights w;   // the authors' profile (configs/llanimation_base.yaml)
  w.norm = train::LossWeights::Norm::L1;
  w.rot = 1, w.pos = 0.01, w.root_pos = 0.01, w.vel = 0.5, w.root_vel = 0.5, w.acc = 0.5, w.kinetic = 0.2;
  w.detach_positions = true;
  w.end_sites = true;
  const train::GestureLoss loss(sk, layout, norm, w);
  const auto gt = npy_of("loss/gt_norm.npy"), pred = npy_of("loss/pred_norm.npy");
  // Their positions (header offsets: their offsets table '01' differs from the header at b_root
  // and b_l_leg, docs/method.md) equal llanim's forward kinematics of the same poses.
  EXPECT_LE(testing::max_abs_diff(loss.joint_positions(npy_of("loss/gt_pose.npy")), npy_of("loss/gt_pos_header_offsets.npy")), 1e-9);
  EXPECT_LE(testing::max_abs_diff(loss.denormalize(gt), npy_of("loss/gt_pose.npy")), 1e-9);
  const auto terms = loss(pred, gt, torch::ones({gt.size(0), gt.size(1)}, torch::kBool));
  const json want = read_json_file(fixture("loss/terms.json"))["terms_header_offsets"];
  const std::map<std::string, std::string> names = {{"rot", "rotation"},     {"pos", "position"},
                                                    {"root_pos", "root_pos"}, {"vel", "velocity"},
                                                    {"root_vel", "root_velocity"}, {"acc", "acceleration"},
                                                    {"kinetic", "kinetic"}};
  for (const auto& [ours, theirs] : names) {
    const double v = terms.parts.at(ours).item<double>(), t = want[theirs].get<double>();
    EXPECT_NEAR(v, t, 1e-5 * std::abs(t)) << ours;
  }
  EXPECT_NEAR(terms.total.item<double>(), want["total"].get<double>(), 1e-5 * want["total"].get<double>());
  // Detached positions: only the rotation term has a gradient.
  auto p = pred.clone().requires_grad_(true);
  const auto t2 = loss(p, gt, torch::ones({gt.size(0), gt.size(1)}, torch::kBool));
  const auto g_total = torch::autograd::grad({t2.total}, {p}, {}, /*retain_graph=*/true)[0];
  const auto g_rot = torch::autograd::grad({t2.parts.at("rot")}, {p})[0];
  EXPECT_LE(testing::max_abs_diff(g_total, g_rot), 1e-15);
}

// ---- Data iterator ----

TEST(ReferenceParity, IteratorYieldsTheAuthorsSegmentsInTheirOrder) {
  const json spec = read_json_file(fixture("data/iterator.json"));
  const int64_t B = spec["batch"], W = spec["bptt"];
  train::DataSources s;   // the authors' profile's data switches
  s.trim_start = 180;
  s.trim_multiple = W;
  const std::set<std::string> exclude = {"trn_2023_v0_139", "trn_2023_v0_181"};
  std::vector<train::TrainingClip> clips;
  std::vector<std::string> names;
  std::vector<int64_t> first_kept;
  for (const auto& c : spec["corpus"]) {   // already in sorted name order
    const std::string prefix = c["prefix"];
    const int64_t n = c["frames"];
    const auto [lo, hi] = train::kept_frames(s, n);
    const json kept = spec["kept_frames"][prefix]["kept"];
    if (exclude.count(prefix)) continue;
    if (lo >= hi) {
      EXPECT_TRUE(kept.is_null()) << prefix;
      continue;
    }
    EXPECT_EQ(kept, json::array({lo, hi})) << prefix;
    train::TrainingClip clip;
    clip.name = prefix;
    const auto frames = torch::arange(lo, hi, torch::kFloat32);
    clip.pose = torch::stack({torch::full({hi - lo}, static_cast<float>(clips.size())), frames}, 1);
    clip.main.speaker = static_cast<int64_t>(clips.size());
    clips.push_back(std::move(clip));
    names.push_back(prefix);
  }
  train::IteratorOptions o;
  o.batch = B;
  o.segment = W;
  o.shuffle = false;
  o.drop_last = true;
  o.use_audio = o.use_text = false;
  train::StreamIterator it(clips, o);
  EXPECT_EQ(it.stream_length(), spec["n_step_per_stream"].get<int64_t>());
  const json steps = spec["steps"];
  ASSERT_EQ(it.steps_per_epoch(), static_cast<int64_t>(steps.size()));
  torch::Tensor prev_first;
  for (const auto& step : steps) {
    const train::Batch b = it.next();
    EXPECT_TRUE(b.valid.all().item<bool>());
    for (const auto& st : step["streams"]) {
      const int64_t k = st["stream"];
      // Runs of (clip, first frame, last frame + 1) in the clips' own frame numbers.
      json runs = json::array();
      for (int64_t t = 0; t < W; ++t) {
        const std::string clip = names[static_cast<size_t>(b.target[k][t][0].item<float>())];
        const int64_t f = static_cast<int64_t>(b.target[k][t][1].item<float>());
        if (!runs.empty() && runs.back()[0] == clip && runs.back()[2] == f) runs.back()[2] = f + 1;
        else runs.push_back({clip, f, f + 1});
      }
      EXPECT_EQ(runs, st["main_runs"]) << "step " << step["step"] << " stream " << k;
    }
    // train.clip_boundary: zero resets the streams whose first frame's clip changed.
    const auto first = b.clip_ids.select(1, 0);
    std::vector<int64_t> zeroed;
    if (prev_first.defined())
      for (int64_t k = 0; k < B; ++k)
        if (first[k].item<int64_t>() != prev_first[k].item<int64_t>()) zeroed.push_back(k);
    EXPECT_EQ(json(zeroed), step["train_py_zeroed_streams_before_step"]) << "step " << step["step"];
    prev_first = first.clone();
  }
}

// ---- Normaliser ----

TEST(ReferenceParity, NormalisersEqualScikitLearns) {
  const auto x = npy_of("normalizer/x.npy"), probe = npy_of("normalizer/probe.npy");
  const auto range = std::get<0>(x.max(0)) - std::get<0>(x.min(0));
  // llanim treats a dimension as constant below a half-range / std of 1e-8 (scikit-learn only
  // below ~1e-15, so it scales float noise up): the columns in between are compared apart.
  const auto tiny = range.gt(0).logical_and(range.lt(2e-8));
  const auto same = tiny.logical_not();
  const auto mm = motion::Normalizer::fit(motion::Normalizer::Kind::MinMax, x).normalize(probe);
  EXPECT_LE(testing::max_abs_diff(mm.index({torch::indexing::Slice(), same}),
                                  npy_of("normalizer/minmax_transform.npy").index({torch::indexing::Slice(), same})), 1e-12);
  const auto sd = motion::Normalizer::fit(motion::Normalizer::Kind::Standard, x).normalize(probe);
  EXPECT_LE(testing::max_abs_diff(sd.index({torch::indexing::Slice(), same}),
                                  npy_of("normalizer/standard_transform.npy").index({torch::indexing::Slice(), same})), 1e-9);
  EXPECT_EQ(tiny.sum().item<int64_t>(), 1);   // column 301 (range 7e-12)
  // The release's fitted scaler (genea23_scaler.pkl) as a llanim normaliser.
  const auto scale = npy_of("normalizer/shipped_scale_.npy").to(torch::kFloat64), min = npy_of("normalizer/shipped_min_.npy").to(torch::kFloat64);
  const auto shipped = motion::Normalizer::from(motion::Normalizer::Kind::MinMax, -min / scale, 1.0 / scale);
  EXPECT_LE(testing::max_abs_diff(shipped.normalize(npy_of("normalizer/shipped_probe.npy").to(torch::kFloat64)),
                                  npy_of("normalizer/shipped_transform.npy")), 1e-5);
}

// ---- Text ----

TEST(ReferenceParity, PunctuationIsStrippedAsTheirWordFeaturesDo) {
  const json t = read_json_file(fixture("text/text.json"));
  std::string tsv;
  for (const auto& line : t["csv_fields"]) tsv += line[0].get<std::string>() + "\t" + line[1].get<std::string>() + "\t" + line[2].get<std::string>() + "\n";
  // (csv_fields: the lines as their csv reader returns them, quotes removed; llanim's TSV reader
  // keeps quote characters, a difference docs/method.md lists.)
  const auto words = data::strip_word_characters(data::parse_transcript(tsv, "text.json"), ",.!?");
  const json want = t["words"];
  ASSERT_EQ(words.size(), want.size());
  for (size_t i = 0; i < words.size(); ++i) {
    EXPECT_EQ(words[i].text, want[i]["word"].get<std::string>()) << i;
    EXPECT_NEAR(words[i].start, want[i]["start"].get<double>(), 1e-9) << i;
    EXPECT_NEAR(words[i].end, want[i]["end"].get<double>(), 1e-9) << i;
    // llanim's frames are start <= t / 30 < end ("naive" in the fixture); theirs lag where one
    // frame would advance past two words, and float np.arange times differ at exact boundaries.
    // A time that falls on a frame time (within 1e-6 frames) may round either way: llanim's
    // frame_word_index keeps such a frame with the word that starts there.
    std::vector<double> st{words[i].start}, en{words[i].end};
    const auto idx = train::frame_word_index(st, en, 200, 30.0);
    const auto on = idx.ge(0).nonzero();
    const json naive = want[i]["naive_start_le_t_lt_end_frames"];
    const auto on_frame = [](double sec) { return std::abs(sec * 30.0 - std::round(sec * 30.0)) < 1e-6; };
    if (naive.is_null()) {
      EXPECT_EQ(on.numel(), 0) << i;
    } else {
      ASSERT_GT(on.numel(), 0) << i;
      const int64_t first = on.min().item<int64_t>(), end = on.max().item<int64_t>() + 1;
      const int64_t want_first = naive[0], want_end = naive[1];
      EXPECT_LE(std::abs(first - want_first), on_frame(words[i].start) ? 1 : 0) << i << " " << words[i].text;
      EXPECT_LE(std::abs(end - want_end), on_frame(words[i].end) ? 1 : 0) << i << " " << words[i].text;
    }
  }
}

}  // namespace
}  // namespace llanim
