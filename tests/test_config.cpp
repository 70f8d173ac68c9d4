// Config loading, overrides and error messages (core/config/config.h).
#include "core/config/config.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "tests/test_util.h"

namespace llanim {
namespace {

using config::Config;

using ::llanim::testing::error_of;

TEST(Config, DefaultsParseAndHaveDocumentedValues) {
  const auto c = Config::defaults();
  EXPECT_EQ(c.get_int("runtime.threads"), 0);
  EXPECT_EQ(c.get_int("motion.smoothing.window"), 9);
  EXPECT_EQ(c.get_int("motion.smoothing.order"), 2);
  EXPECT_EQ(c.get_string("motion.normalizer"), "standard");
  EXPECT_FALSE(c.get_bool("data.swap_roles"));   // GENEA 2023 trn holds both roles already
  EXPECT_EQ(c.get_int("data.speaker_id_offset"), 1);
  EXPECT_EQ(c.get_string("model.attention_span"), "xl");
  EXPECT_EQ(c.get_string("train.select"), "last");
  EXPECT_TRUE(c.is_null("data.root"));
  EXPECT_EQ(c.get_strings("data.exclude"), (std::vector<std::string>{"trn_2023_v0_139", "trn_2023_v0_181"}));
}

TEST(Config, FileAndOverridesMergeInOrder) {
  testing::ScratchDir dir;
  fs_util::write_file_atomic(dir / "base.yaml", "motion:\n  smoothing:\n    window: 11\nsynth:\n  seconds: 12\n");
  fs_util::write_file_atomic(dir / "run.yaml", "inherit: base.yaml\nmotion:\n  normalizer: minmax\n");
  const auto c = Config::load(dir / "run.yaml", {"motion.smoothing.order=3", "data.root=/x/y", "data.exclude=[a, b]"});
  EXPECT_EQ(c.get_int("motion.smoothing.window"), 11);  // from the inherited file
  EXPECT_EQ(c.get_int("motion.smoothing.order"), 3);    // from --set
  EXPECT_EQ(c.get_string("motion.normalizer"), "minmax");
  EXPECT_DOUBLE_EQ(c.get_double("synth.seconds"), 12.0);  // int accepted for a float key
  EXPECT_EQ(c.get_string("data.root"), "/x/y");
  EXPECT_EQ(c.get_strings("data.exclude"), (std::vector<std::string>{"a", "b"}));
  // The resolved config reloads to the same values.
  c.save(dir / "resolved.yaml");
  const auto again = Config::load(dir / "resolved.yaml");
  EXPECT_EQ(again.to_yaml(), c.to_yaml());
}

TEST(Config, UnknownKeyNamesKeyAndClosestValid) {
  testing::ScratchDir dir;
  fs_util::write_file_atomic(dir / "bad.yaml", "motion:\n  smothing:\n    window: 9\n");
  const auto msg = error_of([&] { Config::load(dir / "bad.yaml"); });
  EXPECT_NE(msg.find("bad.yaml"), std::string::npos) << msg;
  EXPECT_NE(msg.find("unknown key 'motion.smothing'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("did you mean 'motion.smoothing'"), std::string::npos) << msg;
  const auto msg2 = error_of([] { Config::load(std::nullopt, {"runtime.thread=2"}); });
  EXPECT_NE(msg2.find("unknown key 'runtime.thread'"), std::string::npos) << msg2;
  EXPECT_NE(msg2.find("'runtime.threads'"), std::string::npos) << msg2;
}

TEST(Config, WrongTypeNamesKeyAndExpectedType) {
  const auto msg = error_of([] { Config::load(std::nullopt, {"motion.smoothing.window=nine"}); });
  EXPECT_NE(msg.find("'motion.smoothing.window' expects an integer"), std::string::npos) << msg;
  const auto msg2 = error_of([] { Config::load(std::nullopt, {"data.swap_roles=3"}); });
  EXPECT_NE(msg2.find("expects a boolean"), std::string::npos) << msg2;
  const auto msg3 = error_of([] { Config::load(std::nullopt, {"motion=3"}); });
  EXPECT_NE(msg3.find("expects a mapping"), std::string::npos) << msg3;
  const auto msg4 = error_of([] { Config::load(std::nullopt, {"synth.seconds=1.5.2"}); });
  EXPECT_NE(msg4.find("expects a number"), std::string::npos) << msg4;
  EXPECT_NE(error_of([] { Config::load(std::nullopt, {"novalue"}); }).find("KEY=VALUE"), std::string::npos);
}

TEST(Config, BadFilesAreClearErrors) {
  testing::ScratchDir dir;
  EXPECT_NE(error_of([&] { Config::load(dir / "missing.yaml"); }).find("missing.yaml: file not found"), std::string::npos);
  fs_util::write_file_atomic(dir / "syntax.yaml", "motion: [unclosed\n");
  EXPECT_NE(error_of([&] { Config::load(dir / "syntax.yaml"); }).find("syntax.yaml: YAML syntax error"), std::string::npos);
  fs_util::write_file_atomic(dir / "list.yaml", "- a\n- b\n");
  EXPECT_NE(error_of([&] { Config::load(dir / "list.yaml"); }).find("mapping at the top level"), std::string::npos);
  fs_util::write_file_atomic(dir / "loop.yaml", "inherit: loop.yaml\n");
  EXPECT_NE(error_of([&] { Config::load(dir / "loop.yaml"); }).find("cycle"), std::string::npos);
}

TEST(Config, GettersRejectWrongTypes) {
  const auto c = Config::defaults();
  EXPECT_THROW(c.get_int("motion.normalizer"), Error);
  EXPECT_THROW(c.get_string("data.root"), Error);  // null: not set
  EXPECT_THROW(c.get_int("no.such.key"), Error);
}

// Values that used to escape as raw library messages (std::stoll, yaml-cpp's "bad conversion"),
// directories read as empty configs, and the integer-only frame rate.
TEST(Config, TypedErrorsNameTheKey) {
  testing::ScratchDir dir;
  const auto big = error_of([] { Config::load(std::nullopt, {"runtime.seed=99999999999999999999"}).get_int("runtime.seed"); });
  EXPECT_NE(big.find("config key 'runtime.seed'"), std::string::npos) << big;
  EXPECT_NE(big.find("does not fit a 64-bit integer"), std::string::npos) << big;
  fs_util::write_file_atomic(dir / "betas.yaml", "train:\n  betas: [0.9, {a: 1}]\n");
  const auto betas = error_of([&] { Config::load(dir / "betas.yaml").get_doubles("train.betas"); });
  EXPECT_NE(betas.find("train.betas"), std::string::npos) << betas;
  EXPECT_EQ(betas.find("bad conversion"), std::string::npos) << betas;
  // A directory is not a config, neither given directly nor inherited.
  std::filesystem::create_directories(dir / "conf.d");
  const auto d = error_of([&] { Config::load(dir / "conf.d"); });
  EXPECT_NE(d.find("conf.d: is a directory"), std::string::npos) << d;
  fs_util::write_file_atomic(dir / "inh.yaml", "inherit: conf.d\n");
  EXPECT_NE(error_of([&] { Config::load(dir / "inh.yaml"); }).find("is a directory"), std::string::npos);
  // Any positive frame rate, written as a number.
  EXPECT_DOUBLE_EQ(Config::load(std::nullopt, {"data.fps=29.97"}).get_double("data.fps"), 29.97);
  fs_util::write_file_atomic(dir / "fps.yaml", "data:\n  fps: 30.0\n");
  EXPECT_DOUBLE_EQ(Config::load(dir / "fps.yaml").get_double("data.fps"), 30.0);
  fs_util::write_file_atomic(dir / "fps_int.yaml", "data:\n  fps: 25\n");   // older configs and runs
  EXPECT_DOUBLE_EQ(Config::load(dir / "fps_int.yaml").get_double("data.fps"), 25.0);
}

TEST(Config, TypedSettersNeedNoQuoting) {
  Config c = Config::defaults();
  c.set_string("data.root", "/data/with: colon # and hash");
  EXPECT_EQ(c.get_string("data.root"), "/data/with: colon # and hash");
  c.set_string("train.cache", "123");
  EXPECT_EQ(c.get_string("train.cache"), "123");
  c.set_int("runtime.seed", -7);
  EXPECT_EQ(c.get_int("runtime.seed"), -7);
  c.set_double("data.fps", 29.97);
  EXPECT_DOUBLE_EQ(c.get_double("data.fps"), 29.97);
  c.set_double("train.lr", 2.0);
  EXPECT_DOUBLE_EQ(c.get_double("train.lr"), 2.0);
  c.set_bool("data.swap_roles", true);
  EXPECT_TRUE(c.get_bool("data.swap_roles"));
  EXPECT_NE(error_of([&] { c.set_string("runtime.seed", "abc"); }).find("expects an integer"), std::string::npos);
  EXPECT_NE(error_of([&] { c.set_int("no.such", 1); }).find("unknown key 'no.such'"), std::string::npos);
  // The resolved config reloads to the same values.
  testing::ScratchDir dir;
  c.save(dir / "c.yaml");
  EXPECT_EQ(Config::load(dir / "c.yaml").to_yaml(), c.to_yaml());
}

TEST(Config, ShippedConfigsLoad) {
  // Every YAML under configs/ must load against the schema.
  for (const auto& e : std::filesystem::directory_iterator(std::filesystem::path(LLANIM_SOURCE_DIR) / "configs")) {
    if (e.path().extension() != ".yaml") continue;
    EXPECT_NO_THROW(Config::load(e.path())) << e.path();
  }
}

}  // namespace
}  // namespace llanim
