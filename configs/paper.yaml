# paper: GPU scale. The paper's and RSMT's network sizes (generator: below),
# device "auto" (CUDA when available).
profile: paper
seed: 0
evaluation:
  table1_seeds: [0, 1, 2]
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
  sweep: {episodes_per_command: 4, seconds: 20.0}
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
  device: auto
# RSMT: the generator's budget and sizes with its own recipe: 10 phase channels, keypoint-velocity
# PAE input (0: 3 x links), 10 context frames and transitions 20 -> 40.
rsmt:
  pae: {input_channels: 0, phase_channels: 10}
  sequences: {context_frames: 10, transition_min: 20, transition_max: 40}
