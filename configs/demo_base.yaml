# Demo-sized LLAnimation (the end-to-end demo on the synthetic corpus, 2 cores): the same
# architecture as the paper at a fraction of its size: d_model 128, 4 heads of 32, d_inner 512,
# 2 self-attention + 1 cross layer, segments of 30 frames (1 s) with 60 frames of memory.
# The variant files (demo_{audio,text,concat,cross}.yaml) inherit this. Feature sizes
# (model.text_dim, model.audio_dim) must match the demo's feature extractors.
# The loss is configs/default.yaml's: every term training, L2, each term scaled by a still pose's
# value (docs/training.md has the measurements behind every choice below).
profile: demo             # llanim's choices at demo size; `llanim train` logs the departures from the authors' profile

runtime:
  seed: 1

data:
  swap_roles: true         # the synthetic corpus holds each interaction once, both speakers at the origin
                           # facing +Z: swapping doubles the training data (GENEA 2023 needs no swap)

model:
  d_model: 128
  n_head: 4
  d_head: 32
  d_inner: 512
  n_self_layers: 2
  n_cross_layers: 1
  dropout: 0.0             # with the velocity terms training, dropout's per-frame noise made the
                           # models still (docs/training.md "What made the models move")
  dropatt: 0.0
  seg_len: 30
  mem_len: 60
  lookahead: 15            # 0.5 s: the corpus's gestures start up to 0.5 s before their word

train:
  batch: 16
  epochs: 33               # with the energy term the heads learn where to nod in 22-33 epochs, not 11
                           # (docs/training.md "The whole body")
  lr: 1.0e-3
  weight_decay: 0.01
  schedule: cosine
  warmup: 50
