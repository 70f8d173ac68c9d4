# LLAnimation with llanim's tuned profile (llanimation_tuned_base.yaml), cross-attention fusion: softmax(X_a X_t^T / sqrt(d)) X_t, audio queries.
inherit: llanimation_tuned_base.yaml

model:
  variant: cross
