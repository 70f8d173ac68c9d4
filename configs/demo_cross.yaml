# Demo-sized LLAnimation, cross variant (sizes in demo_base.yaml).
inherit: demo_base.yaml

model:
  variant: cross
