# Demo-sized LLAnimation, audio variant (sizes in demo_base.yaml).
inherit: demo_base.yaml

model:
  variant: audio
