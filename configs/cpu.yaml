# cpu: a 2-core machine, hours. Mid-sized networks (generator_profile("cpu")).
profile: cpu
seed: 0
evaluation:
  table1_seeds: [0, 1, 2]
  inbetween:
    lengths: [10, 20, 40]
# AMP: 128 MuJoCo robots on 2 cores; one iteration = 128 x 24 policy steps.
# The discriminator keeps the paper's [1024, 512] but takes 5 steps an
# iteration instead of PPO's 20 (it dominates the update time on a CPU).
amp:
  seeds: [0]
  num_envs: 128
  iterations: 1500
  save_interval: 25
  generated_per_gait: 64
  algorithm:
    amp: {num_updates: 5}
policy_eval:
  sweep: {episodes_per_command: 2, seconds: 20.0}
# `quadgen serve --profile cpu` runs these (needs `quadgen services up` or another Prefect server).
schedules:
  - {name: nightly-cpu-paper, flow: paper, profile: cpu, cron: "0 2 * * *"}
