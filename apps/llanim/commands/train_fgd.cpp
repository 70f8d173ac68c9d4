// `llanim train-fgd --data CACHE --out FILE`: trains an own FGD autoencoder on a motion cache's
// world positions (eval/fgd_training.h) for `llanim evaluate --fgd-checkpoint FILE`.
#include <cstdio>
#include <memory>

#include "apps/llanim/command.h"
#include "eval/fgd_training.h"

namespace llanim::cli {
namespace {

struct TrainFgdArgs {
  std::string data, out;
  ConfigOptions config;
};

Registrar reg("train-fgd", "Train an own FGD autoencoder on a motion cache (any skeleton)", [](CLI::App& sub) {
  auto a = std::make_shared<TrainFgdArgs>();
  sub.add_option("--data", a->data, "motion cache written by `llanim prepare`")->required();
  sub.add_option("--out", a->out, "checkpoint to write (a torch zip archive)")->required();
  add_config_options(sub, a->config);
  sub.callback([a] {
    const auto cfg = a->config.resolve();
    auto o = eval::FgdTrainOptions::from_config(cfg);
    o.cache = a->data;
    const auto rep = eval::train_fgd_autoencoder(o, a->out, [&](int64_t epoch, double loss) {
      std::printf("epoch %3lld/%lld  loss %.5f\n", static_cast<long long>(epoch + 1),
                  static_cast<long long>(o.epochs), loss);
      std::fflush(stdout);
    });
    std::printf("train-fgd: %zu joints (%s), %lld tracks, %lld frames, %lld chunks, %lld batches/epoch, %.1f s -> %s\n",
                rep.joints.size(), o.joint_set.c_str(), static_cast<long long>(rep.tracks),
                static_cast<long long>(rep.frames), static_cast<long long>(rep.chunks),
                static_cast<long long>(rep.batches_per_epoch), rep.seconds, a->out.c_str());
  });
}, 66);

}  // namespace
}  // namespace llanim::cli
