# LLAnimation, the authors' profile (docs/method.md "Profiles and departures"): the UEA GENEA 2023
# code as it ran (github JonathanPWindle/UEA-DH-GENEA23: train.py, models/CrossAttentiveTransformerXL.py,
# losses/GeometricKinetic.py, datasets/genea23.py, configs/genea.yaml) plus the changes the
# LLAnimation paper states (Windle, Matthews & Taylor 2024): two more self-attention layers (6 + 2),
# 1300 epochs (their config says 1771), Llama-2-7B word features (4096-d) instead of FastText.
# Every switch where llanim can do otherwise is set here explicitly, to the authors' value; the
# variant files (llanimation_{audio,text,concat,cross}.yaml) inherit this and choose the input.
# The paper's loss as its text states it (every term training) is one switch away:
# `--set loss.detach_positions=false` (configs/llanimation_paper_loss.yaml).
# llanim's own choices are configs/llanimation_tuned_*.yaml.
profile: authors

runtime:
  seed: 1

data:
  swap_roles: false        # GENEA 2023 trn already holds each interaction with both speakers as main agent
  speaker_id_offset: 1     # metadata ids 1..17 -> embeddings 0..16, as the UEA code maps them
  exclude: [trn_2023_v0_139, trn_2023_v0_181]   # empty transcripts; the UEA loader leaves them out
  interlocutor_speaker: main   # their pre-processing names the interlocutor's files with the main agent's id
  trim_start: 180          # datasets/genea23.py drops the first 180 frames of every clip
  trim_to_segment: true    # ... after cutting it to a multiple of seq_length (90) frames

motion:
  normalizer: minmax       # train.py loads a fitted MinMaxScaler(-1, 1) (utils/ds_files/genea23_scaler.pkl),
                           # which overrides the `scalar_type: standard` of configs/genea.yaml

features:
  audio_standardize: false # PASE+ features go in as they are
  text_standardize: false

text:
  strip_punctuation: ",.!?"  # their word-feature script removes these before looking words up

model:
  text_dim: 4096
  audio_dim: 768
  n_speakers: 17
  speaker_dim: 8
  d_model: 1024
  n_head: 32
  d_head: 32
  d_inner: 4096
  n_self_layers: 6         # GENEA 2023: 4; the paper adds two
  n_cross_layers: 2
  dropout: 0.2
  dropatt: 0.0
  seg_len: 90
  mem_len: 180
  attention_span: same_length  # the model always builds Transformer-XL's same_length mask
  cross_memory: main
  lookahead: 0
  hold_constant: false     # every pose dimension is predicted
  fusion_axis: feature     # cross variant: no code released; the paper's text ("on the feature dimension")
  fusion_causal: false     # ... and its formula, which has no mask

loss:                      # losses/GeometricKinetic.py with the weights of configs/genea.yaml, as train.py calls it
  norm: l1
  scale: none
  rot: 1.0
  pos: 0.01
  root_pos: 0.01
  vel: 0.5
  root_vel: 0.5
  acc: 0.5
  kinetic: 0.2
  energy: 0.0                # the authors' loss has no bone-energy term
  energy_windows: [8]
  energy_per_bone: false
  energy_floor: 0.05
  detach_positions: true   # train.py computes positions from detached predictions: only `rot` trains
  end_sites: true
  seams: true              # the previous segment's last 2 frames are prepended ...
  seam_terms: all          # ... and count in every term's mean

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
  shuffle: false           # clips in sorted name order, the same every epoch
  last_segment: drop       # range(0, n_step - bptt, bptt): each stream's last segment is never trained
  clip_boundary: zero      # memory zeroed where a stream's first clip changes, no mask
  select: val_loss         # train.py keeps the checkpoint of the lowest validation loss
