# smoke: CPU, minutes. The whole motion data set, tiny networks, few steps.
# Every section of quadgen/config.py may be overridden here; `quadgen config
# show --profile smoke` prints the effective values, defaults included.
# `generator:` overrides the smoke generator of quadgen/training/generator.py
# (generator_profile("smoke")), e.g.  generator: {cmoe_train: {steps: 500}}
profile: smoke
seed: 0
evaluation:
  inbetween:
    lengths: [10, 20, 40]
