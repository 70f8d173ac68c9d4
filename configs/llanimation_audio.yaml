# LLAnimation, PASE+ audio only: X = W_a [A, S] + b (Table 1: FGD 79.90).
# Paper sizes from llanimation_base.yaml.
inherit: llanimation_base.yaml

model:
  variant: audio
