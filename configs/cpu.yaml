# cpu: a 2-core machine, hours. Mid-sized networks (generator: below).
profile: cpu
seed: 0
evaluation:
  table1_seeds: [0, 1, 2]
  inbetween:
    lengths: [10, 20, 40]
# AMP: 128 MuJoCo robots on 2 cores; one iteration = 128 x 24 policy steps.
# The discriminator keeps the paper's [1024, 512] but takes 5 steps an
# iteration instead of PPO's 20 (it dominates the update time on a CPU).
# AMP sized for 2 cores: two policies train side by side, one simulation thread each.
# Samples are cheap here (a 128-robot rollout costs ~0.3 s) and gradient steps dear, so PPO
# reuses each rollout 2 x 2 times (not 5 x 4) and the discriminator is half as wide with 2 steps
# of 768 pairs: one iteration 1.22 s -> 0.55 s (profiled, 2 threads). The commands are forward
# speed and a gentle yaw rate (no sideways command): the claims evaluation measures vx tracking.
amp:
  seeds: [0]
  num_envs: 128
  iterations: 1200
  save_interval: 25
  generated_per_gait: 64
  env:
    num_threads: 1
    # vx and yaw ranges come from the expert clips (quadgen.stages.policy.expert_commands); yaw_rate is
    # their bound. No forward command under 0.35 m/s but a 10 % share of stand commands: a robot that
    # stands under a 0.35 m/s command scores exp(-0.35^2 / 0.25) = 0.61 of the vx tracking term, below
    # the curriculum's 0.7 even with the stand commands' perfect scores mixed in
    commands: {lin_vel_y: [0.0, 0.0], yaw_rate: [-1.0, 1.0], zero_below: 0.0, min_forward_speed: 0.35, stand_share: 0.1}
  algorithm:
    ppo: {num_learning_epochs: 2, num_mini_batches: 2}
    # AMP for hardware's discriminator recipe: PPO's Adam (1e-3, adaptive) steps it once per PPO
    # mini-batch on a mini-batch's size of pairs (reports/ablations/discriminator_strength.md; the
    # earlier recipe is optimizer: separate, num_updates: 2, batch_size: 768)
    amp: {disc_hidden_dims: [512, 256], optimizer: shared}
policy_eval:
  sweep: {axes: [vx, yaw_rate], episodes_per_command: 2, seconds: 20.0}
# `quadgen serve --profile cpu` runs these (needs `quadgen services up` or another Prefect server).
schedules:
  - {name: nightly-cpu-paper, flow: paper, profile: cpu, cron: "0 2 * * *"}
# The generator: mid-sized networks. Step budgets sized so that 3 seeds of ours and of RSMT
# (same budget) fit ~80 min on 2 idle cores: measured 0.01 / 0.22 / ~0.5 / 0.02 s a step
# (PAE / CMoE / sampler / predictor). Trainer seeds are offsets (10 * seed + offset).
generator:
  profile: cpu
  pae: {phase_channels: 5, window: 61}
  cmoe: {latent_dim: 16, num_experts: 8, encoder_hidden: [256, 256], gate_hidden: [64, 64], expert_hidden: [256, 256]}
  sampler: {encoder_hidden: 256, embedding_dim: 128, lstm_hidden: 256, decoder_hidden: [256, 128], style_dim: 8, style_dropout: 0.1, target_correction: linear}
  phase_predictor: {channels: 128}
  pae_train: {steps: 3000, batch_size: 32, lr: 0.001, weight_decay: 0.0001, optimizer: adamw, schedule: cosine_restarts, restart_period: 375, checkpoint_every: 300, log_every: 50, seed: 1}
  cmoe_train: {steps: 1000, batch_size: 32, lr: 0.001, betas: [0.5, 0.9], amsgrad: true, schedule: linear, log_every: 50, seed: 2}
  sampler_train: {steps: 800, batch_size: 32, lr: 0.001, betas: [0.5, 0.9], amsgrad: true, schedule: linear, checkpoint_every: 80, log_every: 40, seed: 3}
  phase_predictor_train: {steps: 1500, batch_size: 64, lr: 0.001, checkpoint_every: 150, log_every: 50, seed: 4}
  sequences: {crop_frames: 25, context_frames: 10, transition_min: 10, transition_max: 40}
  device: cpu
# RSMT: the generator's budget and sizes with its own recipe: 10 phase channels, keypoint-velocity
# PAE input (0: 3 x links), 10 context frames and transitions 20 -> 40.
rsmt:
  pae: {input_channels: 0, phase_channels: 10}
  sequences: {context_frames: 10, transition_min: 20, transition_max: 40}
