# paper: GPU scale. The paper's and RSMT's network sizes (generator_profile("paper")),
# device "auto" (CUDA when available).
profile: paper
seed: 0
evaluation:
  table1_seeds: [0, 1, 2]
  inbetween:
    lengths: [10, 20, 40]
