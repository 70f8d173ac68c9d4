# LLAnimation, cross-attention fusion: softmax(X_a X_t^T / sqrt(d)) X_t, audio queries (Table 1: FGD 66.87).
# The authors' profile (llanimation_base.yaml: their code as it ran, the paper's sizes).
inherit: llanimation_base.yaml

model:
  variant: cross
