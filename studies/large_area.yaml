# large_area: the multi-UAV extension's own question. Six UAVs over 52 terminals (300 m x 300 m,
# k-means clusters): is one policy shared by every UAV better or worse than one policy per
# cluster, for SAC-SK and for SAC, beside the heuristics (random, hover, greedy, tour; evaluated
# once on the same ten seeds)? The scenario's own settings otherwise (cpu profile,
# learning_starts 3000 for both learners, fresh training episodes).
#
# Budget: the main job's, train.steps = 36000 per UAV (1200 episodes of 30 slots), with the
# scenario's learner settings (velocity actions, reward scale 0.01, SAC-SK window 1); learning
# starts after the scenario's 3000 transitions: 500 steps for a shared learner (six UAVs'
# transitions), 3000 for each independent one (its own cluster's).
#   MULTISWIPT_RAY_CPUS=2 multiswipt study studies/large_area.yaml --out results/large_area --backend ray
# Measured on this project's 2-core machine (the other core busy): sac_sk_shared, the 3 seeds as
# one batch, trained in 1610 s (one seed alone: 620 s). The independent configurations (six
# members per seed) were last sized at window 31 (829 ms per learning step for six SAC-SK
# members); at window 1 they are to be measured before the study runs.
# A larger budget on bigger hardware: --set train.steps=90000 (3000 episodes).
name: large_area
scenarios: [large_area]
algorithms: [sac_sk_shared, sac_sk_independent, sac_shared, sac_independent]
variants:
  sac_sk_shared: {algorithm: sac_sk, sharing: shared}
  sac_sk_independent: {algorithm: sac_sk, sharing: independent}
  sac_shared: {algorithm: sac, sharing: shared}
  sac_independent: {algorithm: sac, sharing: independent}
seeds: 3
train: {steps: 36000, eval_interval: 0, checkpoint_interval: 6000}
report:
  comparisons:
    - [sac_sk_shared, sac_sk_independent]
    - [sac_shared, sac_independent]
    - [sac_sk_shared, sac_shared]
    - [sac_sk_independent, sac_independent]
