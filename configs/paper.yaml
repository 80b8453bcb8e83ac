# paper: GPU scale. The paper's and RSMT's network sizes (generator: below),
# device "auto" (CUDA when available).
profile: paper
seed: 0
evaluation:
  table1_seeds: [0, 1, 2]
  # the fair rows of Table I (issue 23), each over the same seeds and budget
  table1_arms: [rsmt_corrected, ours_uncorrected, ours_predictor]
  inbetween:
    lengths: [10, 20, 40]
# AMP at the scale of the lab's AlienGo setups (REFERENCE section 3): 4096
# robots, 25000 iterations, rollouts and the policy update on the GPU:
# backend auto = MuJoCo Warp on CUDA when a GPU and the `gpu` extra are there;
# otherwise it logs one line saying why and steps MuJoCo on the CPU cores
# (days per policy at this scale). Evaluation stays in CPU MuJoCo and PyBullet.
# See docs/OPERATIONS.md section 5.
amp:
  seeds: [0, 1, 2]
  num_envs: 4096
  iterations: 25000
  save_interval: 100
  generated_per_gait: 512
  device: cuda
  backend: auto
  # commands from the expert clips, none under the floor but a share of stand commands (configs/cpu.yaml)
  env:
    commands: {zero_below: 0.0, min_forward_speed: 0.35, stand_share: 0.1}
policy_eval:
  sweep: {episodes_per_command: 10, seconds: 20.0}
# The generator at RSMT's network sizes (CMoE latent 32, 8 experts, 512 wide; sampler 512 -> 256
# encoders, LSTM 1024; predictor 1024 channels: the defaults of the model configs). Step counts
# are our choice (RSMT's scripts count epochs of its own data set); the learning-rate recipes
# follow RSMT: PAE AdamW 1e-3 / wd 1e-4 / cosine restarts, CVAE and sampler Adam 1e-3, betas
# (0.5, 0.9), amsgrad, linear decay to 1e-5, grad clip 1, batch 32. Trainer seeds are offsets.
generator:
  profile: paper
  pae: {phase_channels: 5, window: 61}
  cmoe: {latent_dim: 32, num_experts: 8, encoder_hidden: [512, 512, 512], gate_hidden: [128, 128], expert_hidden: [512, 512]}
  sampler: {encoder_hidden: 512, embedding_dim: 256, lstm_hidden: 1024, decoder_hidden: [512, 256], style_dim: 16, style_dropout: 0.1, target_correction: linear}
  phase_predictor: {channels: 1024}
  pae_train: {steps: 30000, batch_size: 32, lr: 0.001, weight_decay: 0.0001, optimizer: adamw, schedule: cosine_restarts, restart_period: 1000, checkpoint_every: 1000, log_every: 50, seed: 1}
  cmoe_train: {steps: 100000, batch_size: 32, lr: 0.001, betas: [0.5, 0.9], amsgrad: true, schedule: linear, checkpoint_every: 2000, log_every: 50, seed: 2}
  sampler_train: {steps: 100000, batch_size: 32, lr: 0.001, betas: [0.5, 0.9], amsgrad: true, schedule: linear, checkpoint_every: 2000, log_every: 50, seed: 3}
  phase_predictor_train: {steps: 20000, batch_size: 32, lr: 0.001, checkpoint_every: 1000, log_every: 50, seed: 4}
  sequences: {crop_frames: 25, context_frames: 10, transition_min: 10, transition_max: 40}
  # issue 23, chosen on the validation split (reports/ablations/inbetween_validation_study.md): the
  # joint-limit term acts 0.05 rad inside the limits, linearly, at weight 30 (the paper's squared term at
  # weight 1 has no push at the calf limit the data sits on); the stance and contact terms stay off.
  contacts: {speed_threshold: 0.3, joint_limit_margin: 0.05, joint_limit_power: 1}
  cmoe_loss_weights: {joint_limit: 30.0, stance: 0.0, contact: 0.0, contact_consistency: 0.0}
  sampler_loss_weights: {joint_limit: 30.0, stance: 0.0}
  device: auto
# RSMT: the generator's budget, sizes and transition curriculum (10 context frames, 10 -> 40, as ours:
# issue 23, so no Table I cell lies outside RSMT's trained range and inside ours) with its own recipe:
# 10 phase channels, keypoint-velocity PAE input (0: 3 x links).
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
