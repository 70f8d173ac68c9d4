# The demo's ablation (scripts/demo.sh): the four variants at demo size on the synthetic corpus,
# with the tiny Llama's text features and the built-in audio features (their sizes are taken
# from the caches: model.text_dim / model.audio_dim 0).
inherit: demo_base.yaml

model:
  text_dim: 0
  audio_dim: 0

evaluate:
  train_fgd:
    epochs: 20           # the own FGD autoencoder's loss has nearly levelled off by then on the demo corpus

sweep:
  variants: [audio, text, concat, cross]
  seeds: [1]
  split: val
  train_fgd: true         # FGD with an own autoencoder trained on the demo's motion cache
  jobs: 2                 # two runs at a time, one thread each (1.3x the throughput of one 2-thread run here)
