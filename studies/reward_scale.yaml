# reward_scale: the reward scale for the paper study (studies/paper_fig8.yaml), measured before
# it, on training seeds outside the study's (100-102) and one layout (paper_uniform), with the
# paper's reset (every training episode is episode 0) and paper_fig8's settings otherwise.
# SAC-SK and SAC, the pair the paper's claims name, at four scales each; the scale with the
# higher mean training-episode return over both learners is the one paper_fig8 applies to every
# learner alike (docs/STUDIES.md, "The reward scale").
#
#   multiswipt study studies/reward_scale.yaml --out results/reward_scale
#
# Budget: 15000 steps per cell (500 episodes of 30 slots, learning from step 5000), the
# 500-episode study's; a short sweep, not the paper's budget.
name: reward_scale
scenarios: [paper_uniform]
algorithms: [sac_sk_r1, sac_sk_r0p1, sac_sk_r0p01, sac_sk_r0p001,
             sac_r1, sac_r0p1, sac_r0p01, sac_r0p001]
variants:
  sac_sk_r1:     {algorithm: sac_sk, hyperparameters: {reward_scale: 1.0}}
  sac_sk_r0p1:   {algorithm: sac_sk, hyperparameters: {reward_scale: 0.1}}
  sac_sk_r0p01:  {algorithm: sac_sk, hyperparameters: {reward_scale: 0.01}}
  sac_sk_r0p001: {algorithm: sac_sk, hyperparameters: {reward_scale: 0.001}}
  sac_r1:        {algorithm: sac, hyperparameters: {reward_scale: 1.0}}
  sac_r0p1:      {algorithm: sac, hyperparameters: {reward_scale: 0.1}}
  sac_r0p01:     {algorithm: sac, hyperparameters: {reward_scale: 0.01}}
  sac_r0p001:    {algorithm: sac, hyperparameters: {reward_scale: 0.001}}
seeds: [100, 101, 102]
agent: {profile: cpu}
train: {steps: 15000, eval_interval: 0, checkpoint_interval: 1500}
