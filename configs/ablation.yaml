# The paper's ablation (Table 1) in the authors' profile at the paper's sizes: the four input variants, trained, generated
# and evaluated on GENEA 2023 with `llanim sweep --config configs/ablation.yaml`. Set data.root
# (the GENEA 2023 corpus) and train.cache (its prepare + embed-text + embed-audio cache).
# Each run's config is this file with model.variant and runtime.seed set (see sweep.cpp).
inherit: llanimation_base.yaml

sweep:
  variants: [audio, text, concat, cross]
  seeds: [1]
  out: runs/ablation
  split: val
