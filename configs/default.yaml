# llanim default configuration: every key a config may set, with its default and meaning.
# This file is the schema: a key that is not here is an error, and each value must have the
# type of its default here (an integer is accepted where a float is expected). `~` (null)
# marks an optional path or string. A config file may start with `inherit: other.yaml` to
# start from another config (relative to the file).

profile: ~               # the name of the profile a config belongs to (authors = the authors' code as it ran plus
                          # the paper's stated changes, configs/llanimation_*.yaml; tuned; demo); logged with the
                          # run's departures from the authors' profile (docs/method.md "Profiles and departures")

runtime:
  threads: 0              # LibTorch intra-op threads; 0 = as many as cores are free (re-checked every 2 s while
                          # training, generating, embedding; docs/performance.md). `--threads N` overrides.
  seed: 1                 # global random seed
  deterministic: auto     # true: with threads 0, every usable core whatever the load (no adapting to other
                          # processes), so that the same config and seed give the same numbers on this
                          # machine; false: threads 0 follows the free cores (faster next to other jobs,
                          # the last digits may move); auto: true in every command but the benchmarks
                          # (docs/training.md "What repeats")
  device: cpu             # cpu | cuda (training; cuda needs a build against a CUDA LibTorch, README "Scaling out")
  dtype: float32          # float32 | float64: training precision (float64 for reference checks; 2-3x slower)
  allocator_cache_mb: 0   # MB of freed tensor memory the caching allocator keeps for reuse (training, generation:
                          # fresh pages cost ~8 ms per MB here, core/model/cpu_runtime.h); 0 = a third of physical
                          # memory. Lower it where other jobs need the memory; the peak is logged at the end
  precision: auto         # matrix products: auto (bf16-mixed where the processor has AVX512_BF16 or AMX-BF16,
                          # else 32, with a log line saying why) | 32 (also 32-true, fp32, float32) | bf16-mixed
                          # (also bf16): bf16 operands, float32 sums, weights, optimiser state, norms, softmax,
                          # loss (training, generate, animate, embed-text; docs/performance.md "bfloat16")

data:
  root: ~                 # GENEA 2023 layout root (contains trn/ val/ tst/)
  fps: 30.0               # motion frame rate (frames/s, any positive number); BVH Frame Time must agree
  swap_roles: false       # also train with main agent and interlocutor swapped. Off: GENEA 2023's trn split
                          # already holds every interaction with each speaker as main agent, and a swapped
                          # copy puts the root target in front of the other speaker, facing the other way
                          # (bimodal root position and yaw targets; docs/data.md "Roles")
  speaker_id_offset: 1    # embedding index = metadata.csv speaker id - this (GENEA 2023 ids 1..17 -> 0..16,
                          # as the UEA code maps them); every index must lie in [0, model.n_speakers)
  exclude: [trn_2023_v0_139, trn_2023_v0_181]   # clips left out of training (empty transcripts)
  interlocutor_speaker: own  # own = the interlocutor's inputs carry its own speaker id | main = the main agent's
                          # (the authors' files name both roles from the main agent's metadata columns; docs/data.md)
  trim_start: 0           # frames dropped at the start of every training and validation clip (the authors'
                          # loader drops 180; docs/data.md "Frames a run trains on"); generation keeps every frame
  trim_to_segment: false  # first cut every training and validation clip to a multiple of model.seg_len frames
                          # (the authors' loader does)

motion:
  normalizer: standard    # standard (mean/std, the paper) | minmax (to [-1, 1], the UEA release)
  smoothing:
    window: 9             # Savitzky-Golay window (odd)
    order: 2              # Savitzky-Golay polynomial order

synth:
  clips: 40               # training clips
  val_clips: 0            # val clips; 0 = a quarter of `clips` (at least 2)
  tst_clips: 0            # tst clips; 0 = a quarter of `clips` (at least 2)
  seconds: 30.0           # length of each clip (the mean length with seconds_range)
  seconds_range: [0.0, 0.0]  # [min, max] clip lengths spread around the mean `seconds`; [0, 0] = one length
                          # (`llanim synth --genea-size`: GENEA 2023's 56-567 s, mean 183 s)
  speakers: 4             # distinct speaker ids (styles)
  seed: 7                 # corpus seed: the same seed writes the same corpus byte for byte
  sample_rate: 16000      # WAV sample rate
  turn_seconds: [2.0, 6.0]  # [min, max] length of one speaking turn (the speakers alternate)
  trigger_rate: 0.3       # chance that a word comes from the gesture lexicon (yes no big eat me you); 0.3 gives
                          # each gesture about 80 examples in the default trn split, enough for the demo's
                          # models to learn them in its time budget (docs/training.md; 0.12 was too few)
  stress_rate: 0.35       # chance that a filler word is stressed: sharp audio onset + beat gesture
  laugh_rate: 0.03        # chance that a word slot is laughter (`###`: torso back, shoulder bounce)
  pair_rate: 0.08         # chance that a TSV line holds two words (readers split its time evenly)
  monologue_every: 7      # every n-th clip the interlocutor stays silent (empty TSV); 0 = never
  censor_every: 3         # every n-th clip has a stretch of exactly zero audio (censored); 0 = never
  bvh_precision: 4        # decimals of the BVH frame values

prepare:
  out: ~                  # cache directory (`--out` overrides)

audio:                    # audio features (`llanim embed-audio`; README "Audio features")
  encoder: builtin        # builtin | pase-npy:DIR (official PASE+ .npy per clip) | torchscript:PATH
  resample_quality: sinc_medium  # libsamplerate converter to 16 kHz: sinc_best | sinc_medium | sinc_fastest | linear
  frame_tolerance: 2      # max |audio frames - motion frames| accepted (WAV duration, PASE+ .npy rows)
  builtin:                # the built-in encoder: per 10 ms, log-mel + log energy + log F0 + voicing
    mel_bands: 80         # log-mel bands (Slaney mel scale)
    window_ms: 25.0       # analysis window (Hann)
    hop_ms: 10.0          # spacing of the vectors stacked inside one motion frame
    vectors_per_frame: 3  # vectors concatenated per 33 ms motion frame (PASE+ layout); dim = this * (mel_bands + 3)
    fft_size: 512         # FFT points (power of two >= the window)
    fmin: 0.0             # lowest mel filter edge, Hz
    fmax: 8000.0          # highest mel filter edge, Hz (at most 8000: 16 kHz audio)
    f0_min: 50.0          # lowest F0 searched, Hz
    f0_max: 500.0         # highest F0 searched, Hz (at most 1000)
    yin_threshold: 0.15   # YIN absolute threshold: voiced when the normalised difference dips below it
    log_floor: 1.0e-10    # floor of every log (censored all-zero audio gives ln(floor), never -inf)
  torchscript:
    stack: 1              # sub-frames per motion frame, interpolated from the module's rate and concatenated (3 = PASE+ layout)

llm:
  model: ~                # Llama checkpoint: llama2.c .bin, safetensors file or directory (with config.json), or .gguf (`--model`)
  tokenizer: ~            # its sentencepiece .model (`--tokenizer`; default: tokenizer.model beside the model); vocabularies must match
  layer: -1               # hidden state used: -1 = after the final RMSNorm (HF last_hidden_state), k = after k decoder layers (0 = token embeddings)
  window: 0               # tokens per forward window including BOS; 0 = the model's context length
  window_overlap: 0.5     # fraction of every later window that is left context only, when a transcript exceeds one window
  batch_tokens: 8192      # tokens per forward call (windows of several clips are batched; a big model reads each layer once per batch)
  chunk_tokens: 2048      # token rows per matrix-product chunk (bounds activation memory)
  resident_mb: auto       # MB: keep the weights (bf16 or float32, runtime.precision) in memory when they fit in this; bigger
                          # models are evaluated layer by layer. auto = two thirds of physical memory (a 7B model in bf16,
                          # 12.6 GiB, stays resident on a 24 GB machine; in float32, 25 GiB, it streams); 0 = always stream
  tiny:                   # `llanim make-tiny-llm`: a seeded random Llama with a BPE tokenizer trained on the corpus
    vocab_size: 512       # sentencepiece BPE pieces (lowered automatically when the corpus is too small)
    dim: 64               # model width
    hidden_dim: 172       # feed-forward width
    layers: 2             # decoder layers
    heads: 4              # attention heads
    kv_heads: 2           # key/value heads (grouped-query attention)
    context: 1024         # context length (max_position_embeddings)
    init_std: 0.02        # standard deviation of the random weights (norm weights are 1)
    seed: 1               # weight seed: the same seed writes the same model
    dtype: float32        # stored dtype: float32 | float16 | bfloat16

text:
  out: ~                  # text feature cache directory (`llanim embed-text --out`), usually the prepare cache
  strip_punctuation: ""   # characters removed from every transcript word before it reaches the LLM ("" = none:
                          # "well," takes the state of its "," token; the authors' word features strip ",.!?";
                          # docs/method.md "Features")

features:                 # standardisation of the model's inputs (docs/method.md "Input standardisation"):
                          # per-dimension mean and std fitted on the trn split of a feature cache (stored in
                          # it as audio_stats.* / text_stats.*), copied into each run and applied alike in
                          # train, generate and animate
  audio_standardize: auto # auto (on for the built-in encoder, whose log features have mean -8, std 3) | true | false
  text_standardize: false # word vectors only: silence stays the zero vector

animate:                  # `llanim animate`: a run applied to your own WAV + word-timed transcript (README "Animate")
  max_overlap: 0.05       # seconds a word may start before the previous word ends (recogniser jitter); more is an error
  end_tolerance: 0.05     # seconds the last word may end after the WAV does; more is an error

speech:                   # `llanim align`, `llanim transcribe`, `animate --text` / without a transcript (docs/speech.md)
  acoustic_model: /usr/share/pocketsphinx/model/en-us/en-us           # pocketsphinx acoustic model directory (pocketsphinx-en-us)
  dictionary: /usr/share/pocketsphinx/model/en-us/cmudict-en-us.dict  # pronunciations (CMU dictionary); other words get letter-to-sound rules
  language_model: /usr/share/pocketsphinx/model/en-us/en-us.lm.bin    # n-gram LM for recognition without a transcript
  phone_language_model: /usr/share/pocketsphinx/model/en-us/en-us-phone.lm.bin  # phone LM of the free phone loop the confidence compares with
  min_confidence: 0.001     # an aligned word scoring below this (0-1, docs/speech.md "Confidence") is not in the audio: an error
  min_mean_confidence: 0.1  # a transcript whose words' frame-weighted mean confidence is below this does not match the audio:
                            # an error naming its words below this value
  min_judged_seconds: 0.2   # an aligned word shorter than this is not judged by min_confidence alone (short words score erratically)
  min_voiced_seconds: 0.3   # less voiced sound than this in a WAV is "no speech found"
  silence_probability: 0.1  # of an optional silence between two words of the alignment grammar (0-1]

evaluate:                 # `llanim evaluate`, `llanim train-fgd` (README "Evaluation")
  fgd_checkpoint: ~       # FGD feature extractor: the official GENEA 2023 fgd_autoencoder_30.bin or a
                          # `llanim train-fgd` checkpoint (--fgd-checkpoint overrides); null and no
                          # option: FGD is reported as null with the reason
  manifest: ~             # `llanim synth` manifest.json for semantic-gesture recall (--manifest overrides)
  field_metrics: true     # also the field's metrics (docs/field_metrics.md): jerk, acceleration,
                          # hellinger_speed, cca, l1div, diversity, gac_dice, bc (GENEA 2023 skeleton)
  bootstrap:
    samples: 1000         # bootstrap resamples of the clips (paired real/generated) for 95% intervals; 0 = none
    seed: 1               # resampling seed
  fd:
    joint_set: fgd        # joints of FD_k and FD_g: fgd = the 56 joints of the official GENEA 2023 FGD |
                          # all = every joint of the skeleton, end sites included | list = `joints`
    joints: []            # joint names when joint_set is list
  beat:
    variant: beat2022     # beat2022 (BEAT, Liu et al. 2022) | emage2024 (EMAGE, Liu et al. 2024); see README
    sigma: 0.3            # seconds: width of the Gaussian in exp(-d^2 / (2 sigma^2))
    joints: [b_l_wrist, b_r_wrist]  # joints whose speed minima are motion beats; BA is their mean
    resample_quality: medium  # libsamplerate converter for resampling the audio: best | medium | fastest
    n_fft: 2048           # STFT window (librosa default)
    hop_length: 512       # STFT hop (librosa default)
    n_mels: 128           # mel bands of the onset-strength spectrogram (librosa default)
    fmin: 0.0             # lowest mel frequency, Hz
    fmax: 0.0             # highest mel frequency, Hz; 0 = sample_rate / 2 (librosa default)
    pad_mode: constant    # centred-frame padding: constant (librosa >= 0.10) | reflect (librosa < 0.10)
    top_db: 80.0          # power_to_db floor below the peak, dB
    lag: 1                # onset_strength lag, frames
    max_size: 1           # onset_strength max-filter size over mel bands (1 = off)
    pre_max: 0.03         # peak picking (onset_detect defaults), seconds, converted to floor(s * sr / hop) frames
    post_max: 0.0         # ... + 1 frame
    pre_avg: 0.10
    post_avg: 0.10        # ... + 1 frame
    wait: 0.03
    delta: 0.07           # threshold above the local mean of the [0, 1]-normalised envelope
    beat2022:
      sample_rate: 22050  # audio analysis rate (librosa.load's default); 0 = the file's rate
      backtrack: rms      # onsets moved to the preceding minimum of: rms | envelope | none
      order: 2            # a motion beat is a speed minimum below its `order` neighbours on each side
    emage2024:
      sample_rate: 16000  # EMAGE analyses 16 kHz audio
      backtrack: none
      order: 7
      threshold: 0.3      # minima must exceed this speed, in units of the joint's mean speed over the real clips
  semantic:
    before: 0.5           # search window: from the trigger word's start minus this (s)
    after: 1.0            # ... to its end plus this (s)
    min_hold: 0.2         # held poses must last this long (s)
    oscillation_window: 0.5  # nod/shake: high-pass and RMS window (s)
    context: 3.0          # laugh: baseline lean from this much motion on each side of the window (s)
    control_gap: 3.0      # control windows (false alarms): no trigger of the tested gesture this close (s)
    nod_degrees: 5.0      # head pitch oscillation RMS
    shake_degrees: 5.0    # head yaw oscillation RMS
    laugh_degrees: 3.0    # torso lean back above the baseline
    arms_wide_reach: 0.5  # both wrists outward of the shoulders, arm lengths
    point_reach: 0.7      # a wrist forward of its shoulder, arm lengths
    mouth_distance: 0.8   # a hand this near the mouth (and nearer it than the chest), arm lengths
    chest_distance: 0.75  # a hand this near the chest (and nearer it than the mouth), arm lengths
    joints:               # the joints the detectors read (GENEA 2023 names); pairs are [left, right]
      head: b_head
      mouth: b_jaw
      chest: b_spine2
      neck: b_neck0
      hips: b_root
      eyes: [b_l_eye, b_r_eye]
      shoulders: [b_l_arm, b_r_arm]
      elbows: [b_l_forearm, b_r_forearm]
      wrists: [b_l_wrist, b_r_wrist]
      hands: [b_l_middle1, b_r_middle1]
  movement:
    min_std: 0.5          # degrees: rotation channels whose real temporal std exceeds this count in `movement`
  figure:
    start: 0.0            # beat-timing figure (`--figure CLIP`): first second shown
    seconds: 5.0          # length shown
    joint: b_r_wrist      # joint whose speed and motion beats are drawn
  train_fgd:              # `llanim train-fgd`: an own FGD autoencoder (docs/metrics.md; the official recipe)
    splits: [trn]         # cache splits to train on
    roles: [main-agent]   # roles to train on (main-agent, interloctr)
    joint_set: all        # fgd | all | list (as evaluate.fd.joint_set)
    joints: []            # joint names when joint_set is list
    n_frames: 30          # chunk length (frames)
    stride: 15            # chunk stride for training (frames); evaluation uses n_frames / 2
    epochs: 50
    batch_size: 64        # the last partial batch of an epoch is dropped
    lr: 0.0005            # Adam learning rate
    betas: [0.5, 0.999]   # Adam betas
    min_std: 0.1          # floor of the per-dimension normalisation std (cm)
    seed: 1               # weight initialisation and shuffling seed

model:                    # the cross-attentive Transformer-XL (docs/method.md); defaults = the paper's sizes
  variant: text           # input variant: audio (PASE+ only) | text (Llama only) | concat | cross
  text_dim: 4096          # text feature size (Llama-2-7B hidden size)
  audio_dim: 768          # audio feature size (3 x 256 PASE+ vectors per frame; the built-in audio features may differ)
  pose_dim: 501           # output size: root xyz + 6D per rotation joint (3 + 83 x 6 for GENEA 2023)
  n_speakers: 17          # speaker ids 0 .. n_speakers - 1
  speaker_dim: 8          # learned speaker embedding, concatenated to the features
  d_model: 1024           # model width
  n_head: 32              # attention heads
  d_head: 32              # size of each head
  d_inner: 4096           # feed-forward inner size
  n_self_layers: 6        # self-attention layers over the main agent (GENEA 2023 entry: 4; LLAnimation: 6)
  n_cross_layers: 2       # cross layers with keys/values from the interlocutor (0 = main agent only)
  dropout: 0.2            # dropout on inputs, positions, attention and feed-forward outputs
  dropatt: 0.0            # dropout on attention probabilities
  seg_len: 90             # W: frames per segment (one model call; 3 s at 30 fps)
  mem_len: 180            # frames of cached memory
  attention_span: xl      # keys a frame sees (docs/method.md "Attention span"): xl = Transformer-XL's span, every
                          # memory frame and the segment up to itself | window = itself and at most mem_len frames
                          # back | same_length = itself and mem_len - 1 frames back (the authors' code)
  cross_memory: main      # first cross layer's memory: main (UEA release: the encoder output) | interlocutor (the interlocutor's input)
  fusion_axis: time       # cross variant's attention (docs/method.md "Cross-attention fusion"): time = audio frames
                          # query the text frames of the segment | feature = per frame, a d x d map over the
                          # feature dimension of its audio and text vectors (the paper's "on the feature dimension")
  fusion_causal: true     # cross variant, time axis: an audio frame attends only to text frames up to itself
                          # (false: to every text frame of its segment and clip, the paper's formula has no mask)
  hold_constant: true     # pose dimensions constant in the training data are held at their value, not predicted
                          # (docs/method.md "Constant pose dimensions"; false = the authors' code)
  lookahead: 0            # frames: frame t is given both speakers' features of frame t + lookahead, so a causal
                          # model can start a gesture before its word (0 = the paper's causal model)
  init_std: 0.02          # r_w_bias and r_r_bias are drawn from N(0, init_std)

loss:                     # geometric and kinetic loss (docs/method.md "Loss"); positions in cm, differences per frame
                          # Every term trains. With scale: static each term is 1 for a still mean pose, so the
                          # weights are relative importances; the measurements behind these defaults (and why
                          # the paper's L1 with the UEA weights left the demo's models still) are in
                          # docs/training.md. The authors' setting: configs/llanimation_base.yaml (docs/method.md).
  rot: 1.0                # weight of the distance on the normalised pose vector (6D rotations and root xyz)
  pos: 1.0                # ... on joint positions (cm) relative to the root, from forward kinematics
  root_pos: 0.1           # ... on root positions (cm)
  vel: 0.05               # ... on joint velocities (cm per frame)
  root_vel: 0.01          # ... on root velocity (cm per frame); a still pose's is tiny (the root barely moves),
                          # so 0.05 made root jitter the largest term of a fitted model (docs/training.md)
  acc: 0.02               # ... on joint accelerations (cm per frame^2)
  kinetic: 0.01           # ... on squared joint velocities (cm^2 per frame^2)
  energy: 3.0             # ... on each bone's motion energy per window (the temporal std of its direction), which
                          # does not depend on a motion's phase: what makes the head nod and the torso move
                          # (docs/training.md "The whole body"); 0 = off, the authors' loss has no such term
  energy_windows: [8]     # window lengths of the energy term (frames; windows overlap by half)
  energy_per_bone: true   # each bone's energies divided by their RMS over the training clips' targets, so that a
                          # bone that moves little (a nodding head) counts as much as the arms
  energy_floor: 0.05      # floor of that divisor (bone-direction units; 0.05 = 3 degrees: bones that move less,
                          # the face's small ones, are not scaled up)
  detach_positions: false # true = the UEA release: positions from detached predictions (only `rot` trains)
  norm: l2                # distance of every term: l1 (the paper's) | l2 (squared error, the conditional mean)
  scale: static           # static: each term divided by a still mean pose's value of it on the training clips
                          # (written to loss_scales.json) | none: raw units (cm, per frame; the UEA weights
                          # 1, 0.01, 0.01, 0.5, 0.5, 0.5, 0.2 were chosen for them)
  end_sites: true         # include the 27 end sites (finger tips, head top, toes) in the position terms
  seams: true             # differences across segment seams count: the previous segment's last 2 frames
                          # (target and detached prediction) are prepended, as the UEA train.py does
  seam_terms: differences # differences: the prepended frames only start differences | all: they count in every
                          # term's mean, as the authors' train.py takes it over the joined W + 2 frames

train:                    # optimisation (the paper's: AdamW, lr 1e-5, weight decay 0.01, batch 32, 1300 epochs)
  batch: 32               # streams per step (B)
  epochs: 1300            # passes over the training data
  max_steps: 0            # end the run after this many optimiser steps in all, mid-epoch if need be (0 = no
                          # limit; for a budget or a smoke test of the paper's configs, e.g. scripts/paper.sh)
  lr: 1.0e-5              # AdamW learning rate (peak, with a schedule)
  weight_decay: 0.01      # AdamW decoupled weight decay
  betas: [0.9, 0.999]     # AdamW betas
  grad_clip: 0.0          # clip the global gradient norm to this value; 0 = no clipping
  schedule: constant      # constant | cosine (linear warm-up, then cosine decay to 0)
  warmup: 0               # warm-up steps of the cosine schedule
  val_every: 1            # validation loss every N epochs
  val_every_steps: 0      # also every N optimiser steps inside an epoch (0 = only at epoch ends; an epoch of
                          # GENEA 2023 at the paper's size is hours long), with a checkpoint when it improves
  checkpoint_every: 50    # periodic checkpoint every N epochs (the best one is kept as well)
  keep_checkpoints: 3     # periodic checkpoints kept (the best and the last are always kept)
  log_every: 10           # a metrics.jsonl line (and progress update) every N steps
  select: last            # the checkpoint `best` points at, which generate, animate and sweep use: last (the
                          # final one) | val_loss | val_<term> (lowest on the val split; every L1 term is lower
                          # for still motion than for motion with misplaced gestures, so these reward stillness)
  eps: 1.0e-8             # AdamW epsilon
  shuffle: true           # a new seeded clip order every epoch | false: the clips in name order (the authors' code)
  last_segment: pad       # pad: every frame trains, a stream's last segment padded | drop: each stream's last
                          # segment is left out, full or not (Transformer-XL's iterator, the authors' code)
  clip_boundary: mask     # where a stream moves on to the next clip (docs/method.md "Clip boundaries"): mask =
                          # memory and earlier frames of the other clip are masked, no loss difference spans
                          # two clips | zero = the authors' train.py: a stream whose first frame's clip changed
                          # since the previous step gets zero memory and zero seam targets, nothing is masked
  overfit_clips: 0        # fit check (`llanim train --overfit-clips N`): train on the first N trn clips only and
                          # validate on the same clips; metrics.jsonl's static_* terms are a still mean pose's
  overfit_min_movement: 0.5 # the fit check fails (non-zero exit) when a body part's predicted motion is below this
                          # fraction of the training clips' (temporal std of its pose dimensions; docs/training.md)
  out: ~                  # run directory (`llanim train --out` overrides)
  cache: ~                # motion cache of `llanim prepare` (`--cache` overrides)
  audio_cache: ~          # audio feature cache (`llanim embed-audio`); null = train.cache
  text_cache: ~           # text feature cache (`llanim embed-text`); null = train.cache

distributed:              # data-parallel training over processes and machines (README "Scaling out"); where
                          # torchrun's environment variables are set they win over these keys
  world_size: 1           # processes in all (WORLD_SIZE); train.batch is split evenly between them
  rank: 0                 # this process's rank, 0 .. world_size-1 (RANK); rank 0 writes the run directory
  local_rank: 0           # rank on this machine (LOCAL_RANK): the GPU index with runtime.device cuda
  master_addr: 127.0.0.1  # host of rank 0, which serves the rendezvous store (MASTER_ADDR)
  master_port: 29500      # its TCP port (MASTER_PORT)
  backend: auto           # auto (gloo on cpu, nccl on cuda) | gloo | nccl
  interface: ~            # network interface for Gloo, e.g. eth0 (GLOO_SOCKET_IFNAME); null: loopback when
                          # master_addr is loopback, else the address this host's name resolves to
  timeout_s: 300.0        # rendezvous and every collective: a rank that has not answered by then fails the run
  bucket_mb: 25.0         # gradients are all-reduced in buckets of about this many MiB
  overlap: true           # start a bucket's all-reduce as soon as backward has its gradients, while backward
                          # goes on (PyTorch DDP's way); false: all buckets after backward

render:                   # `llanim render`: BVH (+ WAV) to an MP4 video on the CPU (README "Render a video", docs/render.md)
  width: 640              # frame width in pixels (even); figures side by side share it
  height: 480             # frame height in pixels (even)
  crf: 23                 # x264 quality, 0 (lossless) to 51 (worst); 18-28 is the usual range
  preset: veryfast        # x264 speed preset (ultrafast, superfast, veryfast, faster, fast, medium, slow, ...)
  audio_kbps: 128         # AAC bit rate of the soundtrack
  ffmpeg: ffmpeg          # the ffmpeg executable: a name looked up on PATH, or a path
  threads: 0              # rendering threads (0: the usable cores); ffmpeg encodes beside them

report:                   # `llanim report` (README "Watch the results")
  title: llanim report    # page title
  max_clips: 4            # clips in the player (the first ones by name that every run generated)
  max_curve_points: 2000  # points per training curve (longer runs are thinned evenly)

study_page:               # `llanim study-page`: the pairwise study (README "Watch the results")
  title: Gesture study
  instructions: "You will see pairs of animated characters moving to the same speech. Play each pair, then say which character's gestures match the speech better. Some pairs ask you to give a particular answer: please do as they say."
  question: "Which character's gestures match the speech better?"
  answers: ["Left, clearly", "Left, slightly", "No preference", "Right, slightly", "Right, clearly"]
                          # in this order: clear_left, slight_left, none, slight_right, clear_right
  attention_checks: 2     # extra pairs that ask for a given answer, at random places
  attention_at: 0.4       # the request appears at this fraction of the clip
  require_full_playback: true  # the answers unlock once the pair has played to the end
  include_natural: true   # the ground truth takes part as the system `ground-truth`
  rating:                 # `study-page --design rating`, GENEA's human-likeness study, and `llanim study` on its CSV (docs/study.md)
    question: "How human-like does the motion look?"
    instructions: "Each page shows one speech segment animated several times. Play every version (the buttons below the character) and rate how human-like its motion looks, from 0 (not at all) to 100 (completely human-like). Some versions ask you to set their slider to a given number: please do as they say."
    labels: [Excellent, Good, Fair, Poor, Bad]  # the slider's five bands, top (80-100) to bottom (0-20), as HEMVIP
    audio: true           # each stimulus plays with the clip's speech; GENEA 2022/2023 showed human-likeness muted (false)
    attention_checks: 2   # pages that get one more stimulus asking "set this slider to N" (N in 5-95), at attention_at
    tolerance: 3          # an attention check passes when its rating is within this of N; one miss excludes the participant
    bootstrap: 10000      # resamples of the percentile-bootstrap 95% intervals of each system's median and mean
    seed: 1               # seed of those resamples (each system's stream also depends on its name)
    alpha: 0.05           # level of the Holm-Bonferroni-adjusted pairwise Wilcoxon signed-rank tests
  videos:                 # `study-page --videos`: the MP4 files of a study run elsewhere (docs/study.md "Videos for a study elsewhere")
    width: 640            # pixels of one body's view; a pair's video is twice as wide
    height: 480
    seed: 1               # draws the pairs' order and sides (pairwise) or the systems' order (rating); videos/key.csv says who is where

sweep:                    # `llanim sweep`: the ablation of the paper's Table 1 (README "Training and sweeps")
  variants: [audio, text, concat, cross]  # model.variant of each run
  seeds: [1]              # runtime.seed of each run; several seeds give one row per seed
  out: ~                  # sweep directory: <variant>-seed<seed>/ runs and table.{md,csv,tex} (`--out`)
  split: val              # split generated and evaluated (it needs real main-agent motion)
  jobs: 1                 # runs trained side by side, each in a child process with threads / jobs threads
                          # (a small model trains faster as two 1-thread processes than as one 2-thread one)
  evaluate: true          # evaluate each run against data.root's real motion and audio of `split`
  columns: [fgd, fgd_trn, fd_k, fd_g, ba, semantic_recall, movement, jerk, acceleration, hellinger_speed, cca,
            l1div, diversity, gac_dice, bc]
                          # table.{md,csv,tex} columns, in order (docs/field_metrics.md, docs/metrics.md):
                          # fgd fgd_trn fd_k fd_g ba semantic_recall movement jerk acceleration
                          # hellinger_speed cca cca_mean l1div diversity gac_dice bc bc_corrected; the
                          # real motion gets a row where a column has its own value (ba, recall, jerk,
                          # acceleration, l1div, diversity, bc)
  train_fgd: false        # with evaluate.fgd_checkpoint null: first train an own FGD autoencoder on
                          # train.cache (evaluate.train_fgd settings) into <out>/fgd_autoencoder.bin
                          # (reused by reruns) and report FGD with it
