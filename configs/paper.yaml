# paper: GPU scale. The paper's and RSMT's network sizes (generator_profile("paper")),
# device "auto" (CUDA when available).
profile: paper
seed: 0
evaluation:
  inbetween:
    lengths: [10, 20, 40]
