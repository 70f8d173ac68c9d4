# Demo-sized LLAnimation, concat variant (sizes in demo_base.yaml).
inherit: demo_base.yaml

model:
  variant: concat
