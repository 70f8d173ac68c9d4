# LLAnimation, audio and text concatenated: X = W [A, T, S] + b (Table 1: FGD 47.56).
# The authors' profile (llanimation_base.yaml: their code as it ran, the paper's sizes).
inherit: llanimation_base.yaml

model:
  variant: concat
