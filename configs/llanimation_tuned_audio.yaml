# LLAnimation with llanim's tuned profile (llanimation_tuned_base.yaml), PASE+ audio only: X = W_a [A, S] + b.
inherit: llanimation_tuned_base.yaml

model:
  variant: audio
