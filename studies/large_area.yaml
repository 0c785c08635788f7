# large_area: the multi-UAV extension's own question. Six UAVs over 52 terminals (300 m x 300 m,
# k-means clusters): is one policy shared by every UAV better or worse than one policy per
# cluster, for SAC-SK and for SAC, beside the heuristics (random, hover, greedy, tour; evaluated
# once on the same ten seeds)? The scenario's own settings otherwise (cpu profile,
# learning_starts 3000 for both learners, fresh training episodes).
#
# Budget: train.steps = 9000 per UAV (300 episodes of 30 slots), the budget of `make run`.
# Cost, measured on this project's 2-core machine (see docs/STUDIES.md): shared SAC-SK about
# 300 s per seed (the README's `make run`: 282 s of training); the independent learners are
# one batched update over six members (see the header of studies/paper_fig8.yaml for how the
# measurement was made). 4 configurations x 3 seeds = 12 cells.
#   multiswipt study studies/large_area.yaml --out results/large_area --backend ray
# A larger budget on bigger hardware: --set train.steps=30000 (1000 episodes).
name: large_area
scenarios: [large_area]
algorithms: [sac_sk_shared, sac_sk_independent, sac_shared, sac_independent]
variants:
  sac_sk_shared: {algorithm: sac_sk, sharing: shared}
  sac_sk_independent: {algorithm: sac_sk, sharing: independent}
  sac_shared: {algorithm: sac, sharing: shared}
  sac_independent: {algorithm: sac, sharing: independent}
seeds: 3
train: {steps: 9000, eval_interval: 0, checkpoint_interval: 1500}
report:
  comparisons:
    - [sac_sk_shared, sac_sk_independent]
    - [sac_shared, sac_independent]
    - [sac_sk_shared, sac_shared]
    - [sac_sk_independent, sac_independent]
