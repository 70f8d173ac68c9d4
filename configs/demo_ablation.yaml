# The demo's ablation (scripts/demo.sh): the four variants at demo size on the synthetic corpus,
# with the tiny Llama's text features and the built-in audio features (their sizes are taken
# from the caches: model.text_dim / model.audio_dim 0).
inherit: demo_base.yaml

model:
  text_dim: 0
  audio_dim: 0

sweep:
  variants: [audio, text, concat, cross]
  seeds: [1]
  split: val
