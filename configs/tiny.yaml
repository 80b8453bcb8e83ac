# tiny: the test suite's generator and RSMT (smoke sizes, fewer steps, shorter sequences; ~20-30 s
# on 1 core). Not a run profile: `quadgen.stages.config.generator_profile("tiny")` / `rsmt_profile("tiny")`
# read its two sections. Trainer seeds are offsets (10 * seed + offset).
generator:
  profile: tiny
  pae: {phase_channels: 5, window: 61}
  cmoe: {latent_dim: 8, num_experts: 4, encoder_hidden: [64, 64], gate_hidden: [32, 32], expert_hidden: [64, 64]}
  sampler: {encoder_hidden: 64, embedding_dim: 32, lstm_hidden: 64, decoder_hidden: [64], noise_tta_far: 15.0, style_dim: 4, style_dropout: 0.1, target_correction: linear}
  phase_predictor: {sequence_length: 8, channels: 32, dropout: 0.1}
  pae_train: {steps: 40, batch_size: 32, lr: 0.003, weight_decay: 0.0001, optimizer: adamw, checkpoint_every: 4, log_every: 2, seed: 1}
  cmoe_train: {steps: 100, batch_size: 32, lr: 0.003, betas: [0.5, 0.9], amsgrad: true, schedule: linear, checkpoint_every: 10, log_every: 5, seed: 2}
  sampler_train: {steps: 150, batch_size: 32, lr: 0.005, betas: [0.5, 0.9], amsgrad: true, schedule: linear, checkpoint_every: 15, log_every: 7, seed: 3}
  phase_predictor_train: {steps: 30, batch_size: 64, lr: 0.003, checkpoint_every: 3, log_every: 1, seed: 4}
  sequences: {crop_frames: 8, context_frames: 3, transition_min: 6, transition_max: 10}
  device: cpu
  threads: 1
  progress: false
rsmt:
  pae: {input_channels: 0, phase_channels: 10}
