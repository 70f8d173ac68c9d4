# The authors' profile with the paper's loss as its text states it (Windle et al. 2024): L1 on
# rotations, positions, velocity, acceleration and kinetic energy, every term training. The
# authors' train.py computed positions from detached predictions, so only the rotation term
# trained there; this is the one switch that differs. Use it with a variant, e.g.
# `--config configs/llanimation_paper_loss.yaml --set model.variant=text`.
inherit: llanimation_base.yaml

loss:
  detach_positions: false
