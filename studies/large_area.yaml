# large_area: the multi-UAV extension's own question. Six UAVs over 52 terminals (300 m x 300 m,
# k-means clusters): is one policy shared by every UAV better or worse than one policy per
# cluster, for SAC-SK and for SAC, beside the heuristics (random, hover, greedy, tour; evaluated
# once on the same ten seeds)? The scenario's own settings otherwise (cpu profile,
# learning_starts 3000 for both learners, fresh training episodes).
#
# Budget: train.steps = 9000 per UAV (300 episodes of 30 slots), above `make run`'s 7200;
# learning starts after the scenario's 3000 transitions: 500 steps for a shared learner (six
# UAVs' transitions), 3000 for each independent one (its own cluster's).
#   MULTISWIPT_RAY_CPUS=2 multiswipt study studies/large_area.yaml --out results/large_area --backend ray
# Measured on this project's 2-core machine (shared with other work, nice 15), one seed at 900
# steps learning from transition 300: training took sac_sk_shared 77.8 s (850 learning steps),
# sac_sk_independent 497.6 s (600), sac_shared 8.5 s (850), sac_independent 34.3 s (600):
# 92, 829, 10 and 57 ms per learning step. At 9000 steps:
#   sac_sk_shared 8500 x 0.092 = 780 s, sac_sk_independent 6000 x 0.829 = 4975 s,
#   sac_shared 8500 x 0.010 = 85 s, sac_independent 6000 x 0.057 = 342 s: 6180 s per seed,
#   18550 s for 3 seeds = 5.2 h in one process; with --backend ray the sac_sk_independent
#   configuration (its 3 seeds in turn, 4.1 h) is the longest task and the other three
#   (1.0 h) run beside it: about 4.1 h.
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
