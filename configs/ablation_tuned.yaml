# The paper's ablation (Table 1) at the paper's sizes with llanim's tuned profile
# (llanimation_tuned_base.yaml): `llanim sweep --config configs/ablation_tuned.yaml`. Set data.root
# and train.cache as for configs/ablation.yaml.
inherit: llanimation_tuned_base.yaml

sweep:
  variants: [audio, text, concat, cross]
  seeds: [1]
  out: runs/ablation_tuned
  split: val
