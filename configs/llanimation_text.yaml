# LLAnimation, Llama-2 text only: X = W_t [T, S] + b (Table 1: FGD 61.86).
# Paper sizes from llanimation_base.yaml.
inherit: llanimation_base.yaml

model:
  variant: text
