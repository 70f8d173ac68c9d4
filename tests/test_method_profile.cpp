// Tests of the two named profiles (docs/method.md "Profiles and departures"): the authors' profile
// (configs/llanimation_base.yaml) and the tuned one (configs/llanimation_tuned_base.yaml) each set
// every method switch explicitly, nothing inherited by accident; the authors' profile has the
// values train/method_profile.cpp lists and no departures; the tuned profile's departures are
// the ones docs/method.md names; the demo's are logged.
#include <gtest/gtest.h>

#include <filesystem>
#include <set>

#include <yaml-cpp/yaml.h>

#include "core/config/config.h"
#include "core/model/model_config.h"
#include "tests/test_util.h"
#include "train/method_profile.h"

namespace llanim::train {
namespace {

namespace fs = std::filesystem;

fs::path config_file(const std::string& name) { return fs::path(LLANIM_SOURCE_DIR) / "configs" / name; }

// Whether the YAML file itself (not what it inherits) sets the dotted key.
bool sets_key(const YAML::Node& root, const std::string& key) {
  YAML::Node n;
  n.reset(root);
  size_t pos = 0;
  while (true) {
    const size_t dot = key.find('.', pos);
    const std::string part = key.substr(pos, dot == std::string::npos ? std::string::npos : dot - pos);
    if (!n.IsMap() || !n[part].IsDefined()) return false;
    n.reset(n[part]);   // rebind (operator= would overwrite the node)
    if (dot == std::string::npos) return true;
    pos = dot + 1;
  }
}

TEST(MethodProfile, BothProfilesSetEverySwitchExplicitly) {
  for (const char* file : {"llanimation_base.yaml", "llanimation_tuned_base.yaml"}) {
    SCOPED_TRACE(file);
    const YAML::Node raw = YAML::LoadFile(config_file(file).string());
    EXPECT_FALSE(raw["inherit"].IsDefined()) << "a profile inherits nothing but the defaults";
    for (const auto& s : method_switches()) EXPECT_TRUE(sets_key(raw, s.key)) << s.key;
    for (const char* size : {"model.d_model", "model.n_self_layers", "model.n_cross_layers", "model.seg_len",
                             "model.mem_len", "model.n_speakers", "model.text_dim", "model.audio_dim"})
      EXPECT_TRUE(sets_key(raw, size)) << size;
  }
}

TEST(MethodProfile, TheAuthorsProfileHasNoDepartures) {
  std::set<std::string> keys;
  for (const auto& s : method_switches()) EXPECT_TRUE(keys.insert(s.key).second) << "listed twice: " << s.key;
  for (const char* v : {"audio", "text", "concat", "cross"}) {
    const auto cfg = config::Config::load(config_file(std::string("llanimation_") + v + ".yaml"));
    EXPECT_EQ(profile_name(cfg), "authors");
    const auto d = departures_from_authors(cfg);
    EXPECT_TRUE(d.empty()) << v << ": " << describe_departures(cfg);
    const auto m = model::ModelConfig::from_config(cfg);   // every switch value is valid
    EXPECT_EQ(m.attention_window(), 179);
    EXPECT_EQ(m.n_self_layers, 6);
    EXPECT_EQ(cfg.get_int("train.epochs"), 1300);
  }
  // The paper's loss text is one switch away.
  const auto paper = config::Config::load(config_file("llanimation_paper_loss.yaml"));
  const auto d = departures_from_authors(paper);
  ASSERT_EQ(d.size(), 1u) << describe_departures(paper);
  EXPECT_EQ(d[0].key, "loss.detach_positions");
  EXPECT_EQ(d[0].value, "false");
}

TEST(MethodProfile, TheTunedProfileDepartsWhereDocumented) {
  const auto cfg = config::Config::load(config_file("llanimation_tuned_cross.yaml"));
  EXPECT_EQ(profile_name(cfg), "tuned");
  std::set<std::string> got;
  for (const auto& d : departures_from_authors(cfg)) got.insert(d.key);
  const std::set<std::string> want = {
      "data.trim_start",  "data.trim_to_segment", "data.interlocutor_speaker", "train.shuffle",         "train.last_segment", "train.clip_boundary",
      "motion.normalizer", "features.audio_standardize", "model.attention_span", "model.lookahead",
      "model.hold_constant", "model.fusion_axis", "model.fusion_causal", "model.dropout", "loss.norm", "loss.scale",
      "loss.detach_positions", "loss.pos", "loss.root_pos", "loss.vel", "loss.root_vel", "loss.acc", "loss.kinetic",
      "loss.energy", "loss.seam_terms", "train.select"};
  EXPECT_EQ(got, want);
  EXPECT_NE(describe_departures(cfg).find("loss.norm l2 (authors: l1)"), std::string::npos) << describe_departures(cfg);
  // Numbers compare as numbers, sequences element by element.
  const auto same = config::Config::load(config_file("llanimation_base.yaml"), {"train.lr=0.00001", "train.betas=[0.90, 0.999]"});
  EXPECT_TRUE(departures_from_authors(same).empty()) << describe_departures(same);
}

TEST(MethodProfile, DemoAndDefaultsNameTheirProfile) {
  EXPECT_EQ(profile_name(config::Config::defaults()), "custom");
  const auto demo = config::Config::load(config_file("demo_text.yaml"));
  EXPECT_EQ(profile_name(demo), "demo");
  EXPECT_FALSE(departures_from_authors(demo).empty());
  EXPECT_NE(describe_departures(demo).find("profile demo: "), std::string::npos);
}

TEST(ConfigCommand, PrintsTheResolvedConfigOneKeyOrTheDepartures) {
  // `llanim config`: what every command sees after inherit and --set; --get for scripts
  // (scripts/paper.sh reads train.epochs and sweep.variants with it); an unknown key is the usual
  // config error.
  const std::string base = "--log-level warn config --config " + config_file("llanimation_concat.yaml").string();
  auto r = testing::run_llanim(base + " --get train.epochs");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(r.output, "1300\n");
  r = testing::run_llanim(base + " --set train.epochs=7 --get train.epochs");
  EXPECT_EQ(r.output, "7\n");
  r = testing::run_llanim("--log-level warn config --config " + config_file("ablation.yaml").string() +
                          " --get sweep.variants");
  EXPECT_EQ(r.output, "[audio, text, concat, cross]\n");
  r = testing::run_llanim(base + " --departures");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("profile authors"), std::string::npos) << r.output;
  r = testing::run_llanim("--log-level warn config --config " + config_file("llanimation_tuned_concat.yaml").string() +
                          " --departures");
  EXPECT_NE(r.output.find("loss.norm l2 (authors: l1)"), std::string::npos) << r.output;
  r = testing::run_llanim(base);
  EXPECT_NE(r.output.find("epochs: 1300"), std::string::npos) << r.output;
  r = testing::run_llanim(base + " --get train.epoch");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("unknown key 'train.epoch' (did you mean 'train.epochs'?)"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace llanim::train
