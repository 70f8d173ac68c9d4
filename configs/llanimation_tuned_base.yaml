# LLAnimation at the paper's sizes with llanim's own choices, the tuned profile (docs/method.md
# "Profiles and departures" lists each departure from the authors' profile, its reason and the
# measurement behind it; docs/training.md has the experiments). The variant files
# (llanimation_tuned_{audio,text,concat,cross}.yaml) inherit this and choose the input. Every
# switch is set here explicitly. The measurements were made on the synthetic demo corpus at demo
# size: on GENEA 2023 they are a starting point, not a result.
profile: tuned

runtime:
  seed: 1

data:
  swap_roles: false
  speaker_id_offset: 1
  exclude: [trn_2023_v0_139, trn_2023_v0_181]
  interlocutor_speaker: own  # the interlocutor's own id from metadata.csv
  trim_start: 0            # every frame trains
  trim_to_segment: false

motion:
  normalizer: standard     # the paper's "standardised with training mean/std" (configs/genea.yaml's scalar_type)

features:
  audio_standardize: auto  # on for the built-in encoder's log features, off for PASE+ (docs/method.md)
  text_standardize: false

text:
  strip_punctuation: ",.!?"  # as the authors' (no measurement favours either; one text cache serves both profiles)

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
  dropout: 0.0             # with the velocity terms training, dropout's per-frame noise made the models still
  dropatt: 0.0
  seg_len: 90
  mem_len: 180
  attention_span: xl       # Transformer-XL's published span
  cross_memory: main
  lookahead: 15            # 0.5 s: gestures start before their word
  hold_constant: true      # constant pose dimensions held (positions were 65 cm off without it)
  fusion_axis: time        # audio frames query the segment's text frames
  fusion_causal: true

loss:                      # every term training, L2, each term scaled by a still pose's value
  norm: l2
  scale: static
  rot: 1.0
  pos: 1.0
  root_pos: 0.1
  vel: 0.05
  root_vel: 0.01
  acc: 0.02
  kinetic: 0.01
  energy: 3.0              # the bone-energy term: heads that nod (docs/training.md "The whole body"; measured at demo size)
  energy_windows: [8]
  energy_per_bone: true
  energy_floor: 0.05
  detach_positions: false
  end_sites: true
  seams: true
  seam_terms: differences

train:
  batch: 32
  epochs: 1300
  lr: 1.0e-5
  weight_decay: 0.01
  betas: [0.9, 0.999]
  eps: 1.0e-8
  schedule: constant
  warmup: 0
  grad_clip: 0.0
  shuffle: true            # a new clip order every epoch
  last_segment: pad        # every frame trains
  clip_boundary: mask      # memory of another clip masked, not zeroed; no loss difference spans two clips
  select: last             # the lowest validation loss rewards still models (docs/training.md)
