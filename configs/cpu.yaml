# cpu: a 2-core machine, hours. Mid-sized networks (generator: below).
profile: cpu
seed: 0
evaluation:
  table1_seeds: [0, 1, 2]
  # the fair rows of Table I (issue 23), each over the same seeds and budget
  table1_arms: [rsmt_corrected, ours_uncorrected, ours_predictor]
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
  # Issue 22's grid: 5 seeds where the arm gaps are small (trotting, pacing), 3 for gallop and tripod;
  # two policies train at once (one MuJoCo thread each). A finished policy's cache key does not depend on
  # these lists, so the grid resumes across sessions (`quadgen run amp --profile cpu`).
  seeds: [0, 1, 2]
  seeds_by_gait: {trotting: [0, 1, 2, 3, 4], pacing: [0, 1, 2, 3, 4]}
  max_workers: 2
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
  # issue 21: the tripod stood still under every walk command at the common reward (its vx term pays a
  # robot standing under 0.5 m/s exp(-0.25 / 0.25) = 0.37). A sharper kernel (sigma 0.1: 0.08) and task
  # terms at half the reward (AMP for hardware's lerp 0.5 instead of 0.3) make it walk with FL held up;
  # lerp 0.7 walked with FL down (reports/ablations/tripod_reward_screen_r1.md). Gallop takes the same
  # balance against its overshoot (style pulling toward the clips' speeds, reports/ablations/gallop_offset.md).
  # The curriculum measures tracking with the reward's kernel: at sigma 0.1 its 0.7 asks for a 0.19 m/s RMS
  # error, and gallop's range stalled at 2.07-3.65 of 1.32-3.92 m/s (seed 0, 1200 it). Its threshold 0.41 =
  # exp(-0.3^2 / 0.1) keeps the common recipe's criterion (0.7 = exp(-0.3^2 / 0.25): 0.30 m/s). The
  # tripod's narrow range opened fully at 0.7 (seeds 0 and 1), so it keeps 0.7.
  env_by_gait:
    tripod: {rewards: {tracking_sigma: 0.1, task_lerp: 0.5}}
    gallop: {rewards: {tracking_sigma: 0.1, task_lerp: 0.5}, commands: {curriculum_threshold: 0.41}}
  algorithm:
    ppo: {num_learning_epochs: 2, num_mini_batches: 2}
    # AMP for hardware's discriminator recipe: PPO's Adam (1e-3, adaptive) steps it once per PPO
    # mini-batch on a mini-batch's size of pairs (reports/ablations/discriminator_strength.md; the
    # earlier recipe is optimizer: separate, num_updates: 2, batch_size: 768)
    amp: {disc_hidden_dims: [512, 256], optimizer: shared}
policy_eval:
  # issue 22: >= 10 episodes per command, each its own start and world (policy_eval.episodes:
  # training's randomisation, random heading, joint noise, half the starts from test-clip states);
  # stability: bisection, 20 trials a level, 4 halvings (6 levels per threshold). One policy in
  # both simulators: see README (evaluation time).
  sweep: {axes: [vx, yaw_rate], episodes_per_command: 10, seconds: 10.0}
  claims: {episodes: 10, seconds: 20.0}  # 20 s: the targets ask for no fall in 20 s (issue 21)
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
  # issue 23, chosen on the validation split (reports/ablations/inbetween_validation_study.md): the
  # joint-limit term acts 0.05 rad inside the limits, linearly, at weight 30 (the paper's squared term at
  # weight 1 has no push at the calf limit the data sits on); the stance and contact terms stay off.
  contacts: {speed_threshold: 0.3, joint_limit_margin: 0.05, joint_limit_power: 1}
  cmoe_loss_weights: {joint_limit: 30.0, stance: 0.0, contact: 0.0, contact_consistency: 0.0}
  sampler_loss_weights: {joint_limit: 30.0, stance: 0.0}
  device: cpu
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
