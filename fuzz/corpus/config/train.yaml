inherit: base.yaml
train:
  lr: 1.0e-4
  betas: [0.9, 0.98]
  batch: 8
data:
  fps: 30.0
  exclude: [a, b]
