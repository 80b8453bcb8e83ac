# cpu: a 2-core machine, hours. Mid-sized networks (generator_profile("cpu")).
profile: cpu
seed: 0
evaluation:
  table1_seeds: [0, 1, 2]
  inbetween:
    lengths: [10, 20, 40]
