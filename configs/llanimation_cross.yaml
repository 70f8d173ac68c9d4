# LLAnimation, cross-attention fusion: softmax(X_a X_t^T / sqrt(d)) X_t, audio queries (Table 1: FGD 66.87).
# Paper sizes from llanimation_base.yaml.
inherit: llanimation_base.yaml

model:
  variant: cross
