# smoke: CPU, minutes. Tiny networks, few iterations; the whole data set.
profile: smoke
seed: 0
