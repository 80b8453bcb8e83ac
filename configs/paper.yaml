# paper: GPU scale, the paper's and RSMT's network sizes.
profile: paper
seed: 0
