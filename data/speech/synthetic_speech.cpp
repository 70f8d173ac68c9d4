// Word-by-word espeak-ng utterances with known word spans (see synthetic_speech.h).
#include "data/speech/synthetic_speech.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>

#include "core/audio/audio_io.h"
#include "core/util/error.h"
#include "core/util/fs.h"

extern char** environ;

namespace llanim::data::speech {

namespace {

namespace fs = std::filesystem;

// Runs a program (looked up on PATH) with `args`, output discarded; its exit status, -1 when it
// could not be started.
int run_program(const std::vector<std::string>& args) {
  std::vector<char*> argv;
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) return -1;
  int status = 0;
  if (waitpid(pid, &status, 0) < 0) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// A word's samples without the silence espeak-ng puts around it: from the first to the last
// sample louder than 2% of the word's peak.
std::vector<float> trimmed(const std::vector<float>& x) {
  float peak = 0;
  for (float v : x) peak = std::max(peak, std::fabs(v));
  const float t = 0.02f * peak;
  size_t b = 0, e = x.size();
  while (b < e && std::fabs(x[b]) <= t) ++b;
  while (e > b && std::fabs(x[e - 1]) <= t) --e;
  return std::vector<float>(x.begin() + static_cast<long>(b), x.begin() + static_cast<long>(e));
}

}  // namespace

bool espeak_available() { return run_program({"espeak-ng", "--version"}) == 0; }

SyntheticUtterance speak_word_by_word(const std::vector<std::string>& words, const std::vector<double>& pauses,
                                      const fs::path& work_dir, const std::string& voice) {
  constexpr int kRate = audio::kEncoderRate;
  constexpr double kEdge = 0.5;  // seconds of silence before the first and after the last word
  fs::create_directories(work_dir);
  SyntheticUtterance u;
  u.samples.assign(static_cast<size_t>(kEdge * kRate), 0.0f);
  for (size_t i = 0; i < words.size(); ++i) {
    const std::string& w = words[i];
    const fs::path wav = work_dir / (voice + "-" + fs_util::hash_bytes(w) + ".wav");
    if (!fs::exists(wav)) {
      const fs::path tmp = fs_util::temp_path_for(wav);
      if (run_program({"espeak-ng", "-v", voice, "-w", tmp.string(), "--", w}) != 0) {
        std::error_code ec;
        fs::remove(tmp, ec);
        throw Error("espeak-ng could not speak '" + w + "' (Debian package espeak-ng)");
      }
      fs::rename(tmp, wav);
    }
    const std::vector<float> x = trimmed(audio::read_audio_16k(wav, audio::ResampleQuality::SincMedium).samples);
    SpokenWord s;
    s.text = w;
    s.start = static_cast<double>(u.samples.size()) / kRate;
    u.samples.insert(u.samples.end(), x.begin(), x.end());
    s.end = static_cast<double>(u.samples.size()) / kRate;
    u.words.push_back(s);
    u.text += (i ? " " : "") + w;
    if (i + 1 < words.size()) {
      const double pause = i < pauses.size() ? pauses[i] : 0.15;
      u.samples.insert(u.samples.end(), static_cast<size_t>(std::lround(pause * kRate)), 0.0f);
    }
  }
  u.samples.insert(u.samples.end(), static_cast<size_t>(kEdge * kRate), 0.0f);
  return u;
}

}  // namespace llanim::data::speech
