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
  batch: 16
  epochs: 12               # the validation loss levels off by about epoch 12 (48 epochs: no better)
  lr: 5.0e-4
  weight_decay: 0.01
  schedule: cosine
  warmup: 50

loss:
  # The UEA release's training: only the rotation term has a gradient; the position, velocity,
  # acceleration and kinetic terms are computed and logged. With gradients through every term
  # (configs/default.yaml) the L1 velocity terms favour motion that barely moves: on the demo
  # corpus, after 3 epochs, validation position error 73 cm and velocity error 0.14 (a static
  # pose's) against 2.6 cm and 0.32 with this setting (README "Model and training").
  detach_positions: true
