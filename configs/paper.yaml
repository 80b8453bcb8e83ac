# paper: GPU scale. The paper's and RSMT's network sizes (generator_profile("paper")),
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
policy_eval:
  sweep: {episodes_per_command: 4, seconds: 20.0}
