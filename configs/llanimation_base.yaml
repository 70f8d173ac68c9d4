# LLAnimation at the paper's sizes (Windle, Matthews & Taylor 2024; docs/method.md): cross-attentive
# Transformer-XL with 6 self-attention + 2 cross layers, d_model 1024, 32 heads of 32, d_inner 4096,
# segments of 90 frames with 180 frames of memory, dropout 0.2; AdamW lr 1e-5, weight decay 0.01,
# batch 32, 1300 epochs, seed 1. The variant files (llanimation_{audio,text,concat,cross}.yaml)
# inherit this and choose the input variant. The loss is configs/default.yaml's (every term
# training, L2, scaled by a still pose's terms: docs/training.md); the paper's own L1 with the UEA
# weights in raw units is configs/llanimation_paper_loss.yaml.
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

train:
  batch: 32
  epochs: 1300
  lr: 1.0e-5
  weight_decay: 0.01
  betas: [0.9, 0.999]
  schedule: constant


data:
  swap_roles: false        # GENEA 2023 trn already holds each interaction with both speakers as main agent
  speaker_id_offset: 1     # metadata ids 1..17 -> embeddings 0..16, as the UEA code maps them
