# LLAnimation at the paper's sizes (Windle, Matthews & Taylor 2024; SPEC 1, 2): cross-attentive
# Transformer-XL with 6 self-attention + 2 cross layers, d_model 1024, 32 heads of 32, d_inner 4096,
# segments of 90 frames with 180 frames of memory, dropout 0.2; AdamW lr 1e-5, weight decay 0.01,
# batch 32, 1300 epochs, seed 1. The variant files (llanimation_{audio,text,concat,cross}.yaml)
# inherit this and choose the input variant.
runtime:
  seed: 1

model:
  text_dim: 4096
  audio_dim: 768
  n_speakers: 17
  speaker_dim: 8
  d_model: 1024
  n_head: 32
  d_head: 32
  d_inner: 4096
  n_self_layers: 6
  n_cross_layers: 2
  dropout: 0.2
  dropatt: 0.0
  seg_len: 90
  mem_len: 180

loss:
  rot: 1.0
  pos: 0.01
  root_pos: 0.01
  vel: 0.5
  root_vel: 0.5
  acc: 0.5
  kinetic: 0.2

train:
  batch: 32
  epochs: 1300
  lr: 1.0e-5
  weight_decay: 0.01
  betas: [0.9, 0.999]
  schedule: constant

loss:
  # The UEA release's training: only the rotation term has a gradient; the position, velocity,
  # acceleration and kinetic terms are computed and logged. With gradients through every term
  # (configs/default.yaml) the L1 velocity terms favour motion that barely moves: on the demo
  # corpus, after 3 epochs, validation position error 73 cm and velocity error 0.14 (a static
  # pose's) against 2.6 cm and 0.32 with this setting (README "Model and training").
  detach_positions: true
