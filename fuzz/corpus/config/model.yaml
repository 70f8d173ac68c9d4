model:
  variant: cross
  d_model: 128
runtime:
  seed: 7
