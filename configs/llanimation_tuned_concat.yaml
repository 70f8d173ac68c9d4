# LLAnimation with llanim's tuned profile (llanimation_tuned_base.yaml), audio and text concatenated: X = W [A, T, S] + b.
inherit: llanimation_tuned_base.yaml

model:
  variant: concat
