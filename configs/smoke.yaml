# smoke: CPU, minutes. The whole motion data set, tiny networks, few steps.
# Every section of quadgen/stages/config.py may be overridden here; `quadgen config
# show --profile smoke` prints the effective values, defaults included.
# `generator:` and `rsmt:` (at the end) hold the networks and training budgets.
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
  # commands from the expert clips, none under the floor but a share of stand commands (configs/cpu.yaml)
  env:
    commands: {zero_below: 0.0, min_forward_speed: 0.35, stand_share: 0.1}
  algorithm:
    policy: {actor_hidden_dims: [64, 64], critic_hidden_dims: [64, 64]}
    amp: {disc_hidden_dims: [128, 64], num_updates: 4}
policy_eval:
  sweep: {vx_points: 2, vy_points: 1, yaw_points: 1, episodes_per_command: 1, seconds: 2.0, settle_s: 0.5}
  claims: {episodes: 1, seconds: 2.0, settle_s: 0.5, push_first_s: 0.5, push_interval_s: 1.0, recovery_window_s: 0.5,
           frictions: [0.4, 1.2]}
# The generator: tiny networks, a few hundred steps each (a couple of CPU minutes).
# Trainer seeds are offsets: a run at `seed: s` trains with 10 * s + offset.
# The benchmark's context (10); transitions up to 20 only, to keep the smoke flow in minutes
# (40-frame rollouts cost ~2x a step): its 40-frame cells are extrapolation (cpu/paper train 10 -> 40).
generator:
  profile: smoke
  pae: {phase_channels: 5, window: 61}
  cmoe: {latent_dim: 8, num_experts: 4, encoder_hidden: [64, 64], gate_hidden: [32, 32], expert_hidden: [64, 64]}
  sampler: {encoder_hidden: 64, embedding_dim: 32, lstm_hidden: 64, decoder_hidden: [64], noise_tta_far: 15.0, style_dim: 4, style_dropout: 0.1, target_correction: linear}
  phase_predictor: {sequence_length: 8, channels: 32, dropout: 0.1}
  pae_train: {steps: 300, batch_size: 32, lr: 0.003, weight_decay: 0.0001, optimizer: adamw, checkpoint_every: 30, log_every: 15, seed: 1}
  cmoe_train: {steps: 300, batch_size: 32, lr: 0.002, betas: [0.5, 0.9], amsgrad: true, schedule: linear, checkpoint_every: 30, log_every: 15, seed: 2}
  sampler_train: {steps: 300, batch_size: 32, lr: 0.003, betas: [0.5, 0.9], amsgrad: true, schedule: linear, checkpoint_every: 30, log_every: 15, seed: 3}
  phase_predictor_train: {steps: 200, batch_size: 64, lr: 0.002, checkpoint_every: 20, seed: 4}
  sequences: {crop_frames: 12, context_frames: 10, transition_min: 10, transition_max: 20}
  device: cpu
# RSMT: the generator's budget, sizes and sequences (quadgen.baselines.rsmt.rsmt_from_generator)
# with its own 10 phase channels and keypoint-velocity PAE input (input_channels 0: 3 x links).
rsmt:
  pae: {input_channels: 0, phase_channels: 10}
