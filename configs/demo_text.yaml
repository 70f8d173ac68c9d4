# Demo-sized LLAnimation, text variant (sizes in demo_base.yaml).
inherit: demo_base.yaml

model:
  variant: text
