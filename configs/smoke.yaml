# smoke: CPU, minutes. The whole motion data set, tiny networks, few steps.
# Every section of quadgen/stages/config.py may be overridden here; `quadgen config
# show --profile smoke` prints the effective values, defaults included.
# `generator:` and `rsmt:` (at the end) hold the networks and training budgets.
profile: smoke
seed: 0
evaluation:
  # the fair arm that needs no training of its own (the phase-predictor path); the other arms retrain ours or
  # RSMT (+2 trainings, over the ~25 % the smoke flow may grow): cpu and paper run them all
  table1_arms: [ours_predictor]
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
  claims: {episodes: 2, seconds: 2.0, settle_s: 0.5}
  # smoke: the fewest trials issue 22 allows (20 a level), a two-level ladder (each range's ends), 1 s trials
  stability: {search: ladder, ladder_points: 2, seconds: 1.0, push_at_s: 0.3, judge_window_s: 0.5}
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
  # issue 23, chosen on the validation split (reports/ablations/inbetween_validation_study.md): the
  # joint-limit term acts 0.05 rad inside the limits, linearly, at weight 30 (the paper's squared term at
  # weight 1 has no push at the calf limit the data sits on); the stance and contact terms stay off.
  contacts: {speed_threshold: 0.3, joint_limit_margin: 0.05, joint_limit_power: 1}
  cmoe_loss_weights: {joint_limit: 30.0, stance: 0.0, contact: 0.0, contact_consistency: 0.0}
  sampler_loss_weights: {joint_limit: 30.0, stance: 0.0}
  device: cpu
# RSMT: the generator's budget, sizes and sequences (quadgen.baselines.rsmt.rsmt_from_generator)
# with its own 10 phase channels and keypoint-velocity PAE input (input_channels 0: 3 x links).
rsmt:
  pae: {input_channels: 0, phase_channels: 10}
# Data (quadgen.data): the synthetic tripods' three-legged wave gait (quadgen/data/tripod_synthesis.py),
# one clip per speed; ranges in quadgen.data.config.TripodAugmentConfig.
data:
  # The split: test as always (tail of long runs / hash of short ones, guards); validation carved per gait
  # from the training side (rule 5 of quadgen/data/split.py) so that every gait has windows of the longest
  # evaluated length (context 10 + transition 40) to choose settings on; test never moves.
  split: {validation_window_frames: 50, validation_gait_fraction: 0.15, validation_guard_frames: 10, validation_min_train_frames: 30}
  augment:
    train_speeds: [0.25, 0.35, 0.45, 0.55]
    test_speeds: [0.3, 0.5]
    yaw_rates: [0.0, 0.15, -0.15]
    duration_s: 3.0
    duty_factor: 0.8
    stride_length_m: 0.3
    max_stride_hz: 1.6
    step_height_m: 0.07
    lift_height_m: 0.12
    tuck_back_m: 0.04
    front_foot_inset_m: 0.06
    support_margin_fraction: 0.3
    max_shift_m: 0.08
    height_offset_m: -0.02
    max_residual_m: 0.005
  # the video-extracted clips' ground contact repaired before labelling (quadgen/data/contact_fix.py)
  dataset:
    contact_fix: {sources: [arclab_aliengo], labels: [tripod], smooth_s: 0.05, held_clearance_m: 0.08, max_residual_m: 0.01}
    expert_real_test_gaits: [tripod]
  # The feasibility gate of the AMP expert clips (quadgen/data/feasibility/config.py says how each was chosen);
  # each gait's yaw-rate command is amp.env.commands.yaw_rate unless `commands` sets it.
  feasibility:
    checks:
      gallop: {max_yaw_outside_share: 0.5, max_skating_mps: 0.2, max_penetration_m: 0.02, max_joint_limit_share: 0.0}
      trotting: {max_yaw_outside_share: 0.5, max_skating_mps: 0.2, max_penetration_m: 0.02, max_joint_limit_share: 0.0}
      pacing: {max_yaw_outside_share: 0.5, max_skating_mps: 0.2, max_penetration_m: 0.02, max_joint_limit_share: 0.0}
      tripod: {min_support3_share: 0.3, max_lifted_contact_share: 0.05, min_com_inside_share: 0.3,
               min_median_forward_speed: 0.2, max_yaw_outside_share: 0.5, max_skating_mps: 0.2,
               max_penetration_m: 0.02, max_joint_limit_share: 0.0}
    smooth_s: 0.05
