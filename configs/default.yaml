# llanim default configuration: every key a config may set, with its default and meaning.
# This file is the schema: a key that is not here is an error, and each value must have the
# type of its default here (an integer is accepted where a float is expected). `~` (null)
# marks an optional path or string. A config file may start with `inherit: other.yaml` to
# start from another config (relative to the file).

runtime:
  threads: 0              # LibTorch intra-op threads; 0 = all cores. `--threads N` overrides.
  seed: 1                 # global random seed

data:
  root: ~                 # GENEA 2023 layout root (contains trn/ val/ tst/)
  fps: 30                 # motion frame rate; BVH Frame Time must agree
  swap_roles: true        # also train with main agent and interlocutor swapped
  exclude: [trn_2023_v0_139, trn_2023_v0_181]   # clips left out of training (empty transcripts)

motion:
  normalizer: standard    # standard (mean/std, the paper) | minmax (to [-1, 1], the UEA release)
  smoothing:
    window: 9             # Savitzky-Golay window (odd)
    order: 2              # Savitzky-Golay polynomial order

synth:
  clips: 40               # training clips; val and tst get a quarter each (at least 2)
  seconds: 30.0           # length of each clip
  speakers: 4             # distinct speaker ids (styles)
  seed: 7                 # corpus seed: the same seed writes the same corpus byte for byte
  sample_rate: 16000      # WAV sample rate
  turn_seconds: [2.0, 6.0]  # [min, max] length of one speaking turn (the speakers alternate)
  trigger_rate: 0.12      # chance that a word comes from the gesture lexicon (yes no big eat me you)
  stress_rate: 0.35       # chance that a filler word is stressed: sharp audio onset + beat gesture
  laugh_rate: 0.03        # chance that a word slot is laughter (`###`: torso back, shoulder bounce)
  pair_rate: 0.08         # chance that a TSV line holds two words (readers split its time evenly)
  monologue_every: 7      # every n-th clip the interlocutor stays silent (empty TSV); 0 = never
  censor_every: 3         # every n-th clip has a stretch of exactly zero audio (censored); 0 = never
  bvh_precision: 4        # decimals of the BVH frame values

prepare:
  out: ~                  # cache directory (`--out` overrides)
