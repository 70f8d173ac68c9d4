# LLAnimation, audio and text concatenated: X = W [A, T, S] + b (Table 1: FGD 47.56).
# Paper sizes from llanimation_base.yaml.
inherit: llanimation_base.yaml

model:
  variant: concat
