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
# AMP: a few iterations of small policies, to run every stage end to end.
amp:
  # the two arms of the paper's claim and the time-scaled mocap control beside them
  arms: [mocap, generated, timescaled]
  num_envs: 16
  iterations: 3
  generated_per_gait: 8
  algorithm:
    policy: {actor_hidden_dims: [64, 64], critic_hidden_dims: [64, 64]}
    amp: {disc_hidden_dims: [128, 64], num_updates: 4}
policy_eval:
  sweep: {vx_points: 2, vy_points: 1, yaw_points: 1, episodes_per_command: 1, seconds: 2.0, settle_s: 0.5}
  claims: {episodes: 1, seconds: 2.0, settle_s: 0.5, push_first_s: 0.5, push_interval_s: 1.0, recovery_window_s: 0.5,
           frictions: [0.4, 1.2]}
