# The paper's loss exactly as published (Windle et al. 2024, UEA GENEA 2023 weights): L1 on every
# term in raw units (positions in cm, differences per frame), weights
# 1 rot + 0.01 (pos + root_pos) + 0.5 (vel + root_vel) + 0.5 acc + 0.2 kinetic, every term
# training (not the UEA release's detached positions; for that add loss.detach_positions: true).
# On the demo corpus this setting trained models that barely move (docs/training.md); use it
# to compare with the paper, e.g. `--config configs/llanimation_paper_loss.yaml --set model.variant=text`.
inherit: llanimation_base.yaml

loss:
  norm: l1
  scale: none
  rot: 1.0
  pos: 0.01
  root_pos: 0.01
  vel: 0.5
  root_vel: 0.5
  acc: 0.5
  kinetic: 0.2
  detach_positions: false
