// `llanim embed-audio`: audio features of every track of a GENEA corpus at the motion frame rate,
// into the feature cache (data/audio_cache.h), with the built-in encoder, imported PASE+ files or
// a TorchScript module.
#include <cstdio>

#include <torch/torch.h>

#include "apps/llanim/command.h"
#include "data/audio_cache.h"

namespace llanim::cli {
namespace {

struct EmbedAudioArgs {
  std::string data, out, encoder;
  bool quiet = false;
  ConfigOptions config;
};

Registrar reg("embed-audio", "Audio features per track at 30 fps into the feature cache (builtin, PASE+ .npy, TorchScript)",
              [](CLI::App& sub) {
                auto args = std::make_shared<EmbedAudioArgs>();
                sub.add_option("--data", args->data, "GENEA 2023 layout root with trn/ val/ tst/ (default: data.root)");
                sub.add_option("--out", args->out, "feature cache directory, may be the motion cache (default: prepare.out)");
                sub.add_option("--encoder", args->encoder,
                               "builtin | pase-npy:DIR | torchscript:PATH (default: audio.encoder)");
                sub.add_flag("--quiet", args->quiet, "no progress line");
                add_config_options(sub, args->config);
                sub.callback([args] {
                  auto cfg = args->config.resolve();
                  if (!args->data.empty()) cfg.set_string("data.root", args->data);
                  if (!args->out.empty()) cfg.set_string("prepare.out", args->out);
                  auto options = data::EmbedAudioOptions::from_config(cfg);
                  // Taken as written (a path may hold any character); the index records it.
                  if (!args->encoder.empty()) options.encoder = data::AudioEncoderSpec::parse(args->encoder);
                  options.threads = std::max(1, torch::get_num_threads());
                  options.progress = !args->quiet;
                  const auto report = data::embed_audio(options);
                  std::printf("embed-audio: %s -> %s\n", report.summary().c_str(), options.cache_dir.string().c_str());
                });
              },
              30);

}  // namespace
}  // namespace llanim::cli
