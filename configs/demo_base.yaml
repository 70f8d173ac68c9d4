# Demo-sized LLAnimation (the end-to-end demo on the synthetic corpus, 2 cores): the same
# architecture as the paper at a fraction of its size: d_model 128, 4 heads of 32, d_inner 512,
# 2 self-attention + 1 cross layer, segments of 30 frames (1 s) with 60 frames of memory.
# The variant files (demo_{audio,text,concat,cross}.yaml) inherit this. Feature sizes
# (model.text_dim, model.audio_dim) must match the demo's feature extractors.
runtime:
  seed: 1

model:
  d_model: 128
  n_head: 4
  d_head: 32
  d_inner: 512
  n_self_layers: 2
  n_cross_layers: 1
  dropout: 0.1
  dropatt: 0.0
  seg_len: 30
  mem_len: 60

train:
  batch: 8
  epochs: 30
  lr: 5.0e-4
  weight_decay: 0.01
  schedule: cosine
  warmup: 50
