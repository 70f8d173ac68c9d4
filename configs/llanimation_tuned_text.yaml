# LLAnimation with llanim's tuned profile (llanimation_tuned_base.yaml), Llama-2 text only: X = W_t [T, S] + b.
inherit: llanimation_tuned_base.yaml

model:
  variant: text
