# paper_fig8: the paper's comparison (Fig. 8 and its text) at the paper's budget, in the paper's
# condition: its three layouts x SAC-SK and SAC at 5000 episodes (150000 steps, where the paper's
# curves have converged), x 5 training seeds, with the paper's reset (train.reset_seed: 0 in each
# scenario: every training episode is episode 0) and settings (gamma 0.92, lr 3e-4 / 1e-3,
# tau 5e-3, policy every 2 steps, automatic temperature from 0.2) at the cpu profile's widths and
# batch 256. The report leads with the figures on that training episode, where the paper trained
# and showed its policy, and gives the held-out seeds after it, as generalisation.
#
#   multiswipt study studies/paper_fig8.yaml --out results/paper_fig8
#
# Stopped (Ctrl-C, SIGTERM, a closed sitting), the same command continues: finished cells are
# kept, a cell stopped mid-training resumes from its last checkpoint (every 3000 steps).
#
# Reward scale: 0.01, for every learner alike, as the sweep before this study picked it
# (studies/reward_scale.yaml, results/reward_scale: SAC-SK and SAC at 1, 0.1, 0.01 and 0.001 on
# training seeds 100-102, paper_uniform, 500 episodes; the scale with the higher mean
# training-episode return over both learners; docs/STUDIES.md, "The reward scale").
# `sac_sk_unscaled` keeps the paper's literal setting (no scale).
#
# Budgets: SAC-SK and SAC train 5000 episodes. TD3, DDPG, PPO, the three ablations and
# `sac_sk_unscaled` train 500 episodes (15000 steps; each variant's own train.steps), labelled
# "500 ep" in every table: at 5000 episodes they would add more than 40 h of one core here. The
# 500-episode study of every algorithm without a reward scale is results/paper_fig8_500ep.
#
# Cost on this project's 2-core machine (results/reward_scale, three seeds as one batch, one or
# two other processes running): 15000 steps took SAC-SK 15-22 min and SAC 7.5-8.7 min. At
# 150000 steps (145000 learning steps against 10000) with five seeds per batch (about 1.4x
# three) a configuration takes about 14.5 x 1.4 x its 500-episode batch: SAC-SK about 6 h per
# layout, SAC about 2.5 h, 25 h for the two on three layouts, plus about 3 h for the 500-episode
# cells: about 28 h of one process on a shared machine, run in parts across sittings
# (MULTISWIPT_RAY_CPUS=2 ... --backend ray halves it where both cores are free).
# Measured again on 2026-12-21 (3b0cb60): SAC's batch on paper_uniform ran 45120 of 150000 steps
# in 82 min beside another training (12-17 steps/s once learning starts), on course for about
# 3.5 h in all; a stopped cell resumes only where its checkpoints (5.6 MB per seed at 45000
# steps, not shipped) are still on the machine. The configurations train algorithm by
# algorithm, so SAC-SK and SAC come first on every layout.
name: paper_fig8
scenarios: [paper_uniform, paper_clustered, paper_asymmetric]
algorithms: [sac_sk, sac, sac_sk_unscaled, td3, ddpg, ppo, sac_sk_w1, sru_mlp, kan_only]
variants:
  # The paper's literal setting: no reward scale (500 episodes).
  sac_sk_unscaled:
    algorithm: sac_sk
    hyperparameters: {reward_scale: 1.0}
    train: {steps: 15000}
  # The paper's other learners at 500 episodes (named like the learners, so the claims read them).
  td3: {algorithm: td3, train: {steps: 15000}}
  ddpg: {algorithm: ddpg, train: {steps: 15000}}
  ppo: {algorithm: ppo, train: {steps: 15000}}
  # Ablations the paper does not have (which part of SAC-SK carries a gain?), at the cpu
  # profile's widths (actor SRU 1x64 -> 64, 64; critics SRU 1x64 -> 64 -> Q), 500 episodes.
  sac_sk_w1:                 # SAC-SK without memory: the SRU sees one observation
    algorithm: sac_sk
    hyperparameters: {window: 1}
    train: {steps: 15000}
  sru_mlp:                   # the SRU over the episode so far, then ReLU layers (no KAN)
    algorithm: sac
    hyperparameters: {network: sru_mlp, window: null, actor_kan: [64, 64], critic_kan: [64]}
    train: {steps: 15000}
  kan_only:                  # KAN layers on the newest observation (no SRU)
    algorithm: sac
    hyperparameters: {network: kan, window: 1, actor_kan: [64, 64], critic_kan: [64],
                      critic_head: kan}
    train: {steps: 15000}
seeds: 5
agent: {profile: cpu, hyperparameters: {reward_scale: 0.01}}
train: {steps: 150000, eval_interval: 0, checkpoint_interval: 3000}
