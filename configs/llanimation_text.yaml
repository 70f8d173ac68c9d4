# LLAnimation, Llama-2 text only: X = W_t [T, S] + b (Table 1: FGD 61.86).
# The authors' profile (llanimation_base.yaml: their code as it ran, the paper's sizes).
inherit: llanimation_base.yaml

model:
  variant: text
