# cpu: a 2-core machine, hours.
profile: cpu
seed: 0
