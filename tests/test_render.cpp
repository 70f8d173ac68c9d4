// `llanim render` (core/render): the MP4 that ffprobe reads (H.264 yuv420p, AAC, the index at the
// front), one video frame per BVH frame, the audio as long as the WAV, no blank frame, pixels that
// change only where a joint moves, --compare --blind and its key; and the pieces: the body style's
// rules, the head of the GENEA skeleton, the camera framing, the captions.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <set>

#include <nlohmann/json.hpp>

#include "core/audio/audio_io.h"
#include "core/motion/bvh.h"
#include "core/render/body_model.h"
#include "core/render/bitmap_font.h"
#include "core/render/body_style.h"
#include "core/render/camera.h"
#include "core/render/overlay.h"
#include "core/render/render_video.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "core/util/json_file.h"
#include "data/synth/genea_skeleton.h"
#include "data/synth/random_motion.h"
#include "test_util.h"

namespace llanim {
namespace {

namespace fs = std::filesystem;
using render::Caption;

bool have_ffmpeg() { return testing::run_command("ffmpeg -version && ffprobe -version").status == 0; }
#define SKIP_WITHOUT_FFMPEG() \
  if (!have_ffmpeg()) GTEST_SKIP() << "ffmpeg/ffprobe not installed (scripts/setup.sh installs Debian's ffmpeg)"

// A still GENEA 2023 figure (every channel 0) for `frames` frames at 30 fps.
motion::BvhMotion still_motion(int64_t frames) {
  motion::BvhMotion m;
  m.skeleton = data::synth::genea2023_skeleton();
  m.num_frames = frames;
  m.values.assign(static_cast<size_t>(frames * m.skeleton.num_channels), 0.0);
  return m;
}

// One number of ffprobe's output for a stream entry, e.g. ("v:0", "nb_read_frames").
std::string probe(const fs::path& file, const std::string& stream, const std::string& entry, bool count = false) {
  const auto r = testing::run_command("ffprobe -v error " + std::string(count ? "-count_frames " : "") + "-select_streams " +
                                      stream + " -show_entries stream=" + entry + " -of default=nw=1:nk=1 " + file.string());
  EXPECT_EQ(r.status, 0) << r.output;
  std::string s = r.output;
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r')) s.pop_back();
  return s;
}

// Every frame decoded to rgb24: (frames, height, width, 3) bytes.
std::string decode_rgb(const fs::path& file, const fs::path& raw) {
  const auto r = testing::run_command("ffmpeg -v error -y -i " + file.string() + " -f rawvideo -pix_fmt rgb24 " + raw.string());
  EXPECT_EQ(r.status, 0) << r.output;
  return fs_util::read_file(raw);
}

// Lit body pixels: the body's blue (body_style.json color.body) is the only strongly blue thing.
bool body_coloured(const uint8_t* p) { return p[2] > p[0] + 40 && p[2] > p[1] + 10; }

TEST(RenderVideo, TheFileHasOneFramePerBvhFrameTheWavsAudioAndNoBlankFrame) {
  SKIP_WITHOUT_FFMPEG();
  testing::ScratchDir d;
  data::synth::RandomMotionOptions o;
  o.bands = {{/*rotation_amplitude=*/10.0, /*position_amplitude=*/3.0, /*min_hz=*/0.2, /*max_hz=*/1.0}};
  o.rotation_offset_width = 10.0;
  motion::write_bvh(d / "a.bvh", data::synth::random_smooth_motion(data::synth::genea2023_skeleton(), 75, 3, o));
  const int rate = 22050;
  audio::write_audio(d / "a.wav", std::vector<float>(static_cast<size_t>(2.5 * rate), 0.05f), 1, rate);
  render::RenderRequest req;
  req.figures = {{d / "a.bvh", "a"}};
  req.wav = d / "a.wav";
  req.captions = {{0.1, 0.5, "hello"}, {0.6, 1.0, "world"}};
  req.width = 160, req.height = 120;
  req.out = d / "out" / "a.mp4";
  const auto report = render::render_video(req);
  EXPECT_EQ(report.frames, 75);
  EXPECT_NEAR(report.fps, 30.0, 1e-3);
  ASSERT_TRUE(fs::exists(req.out));
  EXPECT_EQ(probe(req.out, "v:0", "codec_name"), "h264");
  EXPECT_EQ(probe(req.out, "v:0", "pix_fmt"), "yuv420p");
  EXPECT_EQ(probe(req.out, "v:0", "width"), "160");
  EXPECT_EQ(probe(req.out, "v:0", "nb_read_frames", /*count=*/true), "75");
  EXPECT_EQ(probe(req.out, "a:0", "codec_name"), "aac");
  const double audio_seconds = std::atof(probe(req.out, "a:0", "duration").c_str());
  EXPECT_NEAR(audio_seconds, 2.5, 1024.0 / rate + 1e-3);
  // -movflags +faststart: the index (moov) comes before the media data (mdat).
  const std::string bytes = fs_util::read_file(req.out);
  EXPECT_LT(bytes.find("moov"), bytes.find("mdat"));
  const std::string rgb = decode_rgb(req.out, d / "a.rgb");
  const size_t frame_bytes = 160 * 120 * 3;
  ASSERT_EQ(rgb.size(), 75 * frame_bytes);
  for (size_t f = 0; f < 75; ++f) {
    int body = 0;
    for (size_t i = 0; i < frame_bytes; i += 3) body += body_coloured(reinterpret_cast<const uint8_t*>(rgb.data()) + f * frame_bytes + i);
    EXPECT_GT(body, 100) << "frame " << f << " shows no body";
  }
  // Nothing but the video is left beside it.
  int files = 0;
  for (const auto& e : fs::directory_iterator(d / "out")) files += static_cast<int>(e.is_regular_file());
  EXPECT_EQ(files, 1);
}

TEST(RenderVideo, PixelsChangeNearTheArmThatMovesAndNotOnTheOtherSide) {
  SKIP_WITHOUT_FFMPEG();
  testing::ScratchDir d;
  motion::BvhMotion m = still_motion(30);
  // The right arm (the figure's right: -X, the image's left, since it faces the camera) swings.
  const int arm = m.skeleton.require("b_r_arm"), forearm = m.skeleton.require("b_r_forearm");
  for (int64_t f = 0; f < m.num_frames; ++f) {
    m.frame(f)[m.skeleton.joints[arm].first_channel] = 50.0 * std::sin(0.2 * static_cast<double>(f));
    m.frame(f)[m.skeleton.joints[forearm].first_channel + 2] = 40.0 * std::sin(0.3 * static_cast<double>(f));
  }
  motion::write_bvh(d / "arm.bvh", m);
  render::RenderRequest req;
  req.figures = {{d / "arm.bvh", ""}};
  req.width = 160, req.height = 120;
  req.out = d / "arm.mp4";
  render::render_video(req);
  const std::string rgb = decode_rgb(req.out, d / "arm.rgb");
  const size_t W = 160, H = 120, frame_bytes = W * H * 3;
  ASSERT_EQ(rgb.size(), 30 * frame_bytes);
  const auto* px = reinterpret_cast<const uint8_t*>(rgb.data());
  int left = 0, right = 0;
  for (size_t y = 0; y < H; ++y)
    for (size_t x = 0; x < W; ++x) {
      int lo = 255, hi = 0;
      for (size_t f = 0; f < 30; ++f) {
        const int v = px[f * frame_bytes + (y * W + x) * 3 + 2];
        lo = std::min(lo, v), hi = std::max(hi, v);
      }
      if (hi - lo > 40) (x < W / 2 - 4 ? left : x > W / 2 + 4 ? right : lo) += 1;
    }
  EXPECT_GT(left, 40) << "the moving arm's side did not change";
  EXPECT_EQ(right, 0) << "pixels changed on the side of the still arm";
}

TEST(RenderVideo, ALongerWavHoldsTheLastPoseUntilTheAudioEnds) {
  SKIP_WITHOUT_FFMPEG();
  testing::ScratchDir d;
  motion::write_bvh(d / "short.bvh", still_motion(15));  // 0.5 s
  audio::write_audio(d / "long.wav", std::vector<float>(16000, 0.05f), 1, 16000);  // 1 s
  render::RenderRequest req;
  req.figures = {{d / "short.bvh", "short"}};
  req.wav = d / "long.wav";
  req.width = 64, req.height = 48;
  req.out = d / "long.mp4";
  const auto report = render::render_video(req);
  EXPECT_EQ(report.frames, 30);
  EXPECT_EQ(probe(req.out, "v:0", "nb_read_frames", /*count=*/true), "30");
}

TEST(RenderCli, CompareBlindShufflesAndWritesTheKey) {
  SKIP_WITHOUT_FFMPEG();
  testing::ScratchDir d;
  motion::write_bvh(d / "sys.bvh", still_motion(10));
  motion::write_bvh(d / "truth.bvh", still_motion(12));
  const auto r = testing::run_llanim("render --compare " + (d / "sys.bvh").string() + " " + (d / "truth.bvh").string() +
                                     " --blind --key " + (d / "key.json").string() + " --seed 5 --width 128 --height 96 --out " +
                                     (d / "cmp.mp4").string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("render: 12 frames"), std::string::npos) << r.output;  // the shorter one holds its last pose
  const auto key = read_json_file(d / "key.json");
  EXPECT_EQ(key["seed"], 5);
  ASSERT_EQ(key["positions"].size(), 2u);
  std::set<std::string> stems;
  for (const auto& p : key["positions"]) stems.insert(fs::path(p["bvh"].get<std::string>()).stem().string());
  EXPECT_EQ(stems, (std::set<std::string>{"sys", "truth"}));
  EXPECT_EQ(key["positions"][0]["side"], "left");
  EXPECT_EQ(probe(d / "cmp.mp4", "v:0", "width"), "128");
}

TEST(RenderStyle, TheBuiltInLookParsesAndClassifiesGeneaJoints) {
  const auto& s = render::BodyStyle::builtin();
  using render::PartClass;
  EXPECT_EQ(s.classify("b_r_forearm"), PartClass::ArmLower);
  EXPECT_EQ(s.classify("b_l_arm_twist"), PartClass::ArmUpper);
  EXPECT_EQ(s.classify("b_r_index2"), PartClass::Finger);
  EXPECT_EQ(s.classify("b_l_upleg"), PartClass::LegUpper);
  EXPECT_EQ(s.classify("b_jaw"), PartClass::Hidden);
  EXPECT_EQ(s.classify("b_head_null"), PartClass::Head);
  EXPECT_EQ(s.classify("body_world"), PartClass::Hidden);
  EXPECT_EQ(s.classify("Neck"), PartClass::Neck);
  EXPECT_EQ(s.classify("something"), PartClass::Other);
  EXPECT_LT(s.light_direction.y, 0.0f);
  EXPECT_THROW(render::BodyStyle::parse("{\"radius\": {}}", "x.json"), Error);
}

TEST(RenderStyle, TheGeneaSkeletonGetsOneHeadSphereAndThinFingers) {
  const auto& style = render::BodyStyle::builtin();
  const auto skeleton = data::synth::genea2023_skeleton();
  const auto body = render::BodyModel::build(skeleton, style);
  EXPECT_NEAR(body.height, render::rest_height(skeleton), 1e-3);
  EXPECT_GT(body.height, 150.0f);
  int spheres = 0, fingers = 0;
  for (const auto& p : body.parts) {
    spheres += p.sphere;
    fingers += std::abs(p.radius - style.radius_of(render::PartClass::Finger) * body.height) < 1e-4f;
  }
  EXPECT_EQ(spheres, 1);
  EXPECT_EQ(fingers, 32);  // per hand: three segments of each finger, four of the thumb
}

TEST(RenderCamera, TheFramedBoxFitsTheViewAndTheFigureFacesIt) {
  const auto& style = render::BodyStyle::builtin();
  render::Bounds box;
  box.add(render::Vec3{-90, 0, -10});
  box.add(render::Vec3{90, 172, 12});
  for (const auto& [w, h] : {std::pair{640, 480}, std::pair{320, 480}}) {
    const auto cam = render::Camera::frame(box, style, w, h);
    EXPECT_GT(cam.eye.z, 100.0f);  // on the +Z side, where the figures face
    for (const float x : {box.lo.x, box.hi.x})
      for (const float y : {box.lo.y, box.hi.y})
        for (const float z : {box.lo.z, box.hi.z}) {
          float sx, sy, depth;
          cam.project({x, y, z}, sx, sy, depth);
          EXPECT_GT(sx, 0.0f);
          EXPECT_LT(sx, w);
          EXPECT_GT(sy, 0.0f);
          EXPECT_LT(sy, h);
        }
    // The ray through a pixel projects back onto it.
    float sx, sy, depth;
    cam.project(cam.eye + cam.ray(17, 33) * 300.0f, sx, sy, depth);
    EXPECT_NEAR(sx, 17.0f, 1e-2);
    EXPECT_NEAR(sy, 33.0f, 1e-2);
  }
}

TEST(RenderCaptions, TheWordsOfTheCurrentTwoSecondsWhileSpoken) {
  const std::vector<Caption> words = {{0.2, 0.5, "so"}, {0.6, 1.0, "we"}, {2.1, 2.5, "moved"}, {2.6, 3.0, "on"}};
  EXPECT_EQ(render::caption_at(words, 0.1, 80), "");
  EXPECT_EQ(render::caption_at(words, 0.3, 80), "so");
  EXPECT_EQ(render::caption_at(words, 0.9, 80), "so we");
  EXPECT_EQ(render::caption_at(words, 1.4, 80), "so we");   // lingers half a second
  EXPECT_EQ(render::caption_at(words, 1.8, 80), "");
  EXPECT_EQ(render::caption_at(words, 2.7, 80), "moved on");
  EXPECT_EQ(render::caption_at(words, 2.7, 4), "on");       // the earliest words give way
  EXPECT_EQ(render::caption_at(words, 9.0, 80), "");
  EXPECT_EQ(render::ascii_text("caf\xc3\xa9 \xe2\x80\x9cok\xe2\x80\x9d\t"), "caf? ?ok??");
}

}  // namespace
}  // namespace llanim
