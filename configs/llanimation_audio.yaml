# LLAnimation, PASE+ audio only: X = W_a [A, S] + b (Table 1: FGD 79.90).
# The authors' profile (llanimation_base.yaml: their code as it ran, the paper's sizes).
inherit: llanimation_base.yaml

model:
  variant: audio
