# large_area at the main job's settings: six UAVs over 52 terminals (300 m x 300 m, k-means
# clusters). Is one policy shared by every UAV better or worse than one policy per cluster, for
# SAC-SK and for SAC, and does each stay above `triage`? The heuristics, `triage` and the
# `oracle` among them, are evaluated once on the same ten seeds.
#
# Every cell learns as `make run` does (e42 in docs/AGENTS.md; pinned here so the cells stay one
# with the study whatever the scenario's defaults become): a choice among triage's move and every
# terminal of the cluster (action.snap: slot, residual: triage), discrete SAC over it with the
# set encoder, 40 rollout episodes in replay whose choices it clones, 10000 steps alone first,
# 3000 env steps per UAV. An independent cell's six learners each play and clone the 40 episodes
# on their own cluster.
#   multiswipt study studies/large_area.yaml --out results/large_area
# The former settings' study (velocity actions, no anchor, 36000 steps) is
# studies/large_area_former.yaml, shipped as results/large_area_former.
name: large_area
scenarios: [large_area]
algorithms: [sac_sk_shared, sac_sk_independent, sac_shared, sac_independent]
variants:
  sac_sk_shared: {algorithm: sac_sk, sharing: shared}
  # learning_starts counts a learner's own transitions: a shared learner gets six UAVs' a step,
  # an independent member one, so the scenario's 3000 (500 steps of random play) would leave an
  # independent member random for its whole budget of 3000 steps, and never updated
  sac_sk_independent: {algorithm: sac_sk, sharing: independent, hyperparameters: {learning_starts: 500}}
  sac_shared: {algorithm: sac, sharing: shared}
  sac_independent: {algorithm: sac, sharing: independent, hyperparameters: {learning_starts: 500}}
seeds: 3
agent:
  hyperparameters: {window: 1, set_encoder: true, policy_head: categorical,
                    demonstrations: rollout, demo_episodes: 40, demo_bc: 10.0,
                    demo_bc_normalise: true, demo_pretrain: 10000}
observation: {triage: true}
action: {snap: slot, residual: triage}
train: {steps: 3000, eval_interval: 0, checkpoint_interval: 3000}
# the ten seeds its cells were evaluated on (the main job now has 50), and the learned policy in
# every cluster, as the cells were made (the main job chooses each cluster's controller,
# eval.choice, since the study was run)
eval: {episodes: 10, choice: {rule: null}}
report:
  comparisons:
    - [sac_sk_shared, sac_sk_independent]
    - [sac_shared, sac_independent]
    - [sac_sk_shared, sac_shared]
    - [sac_sk_independent, sac_independent]
