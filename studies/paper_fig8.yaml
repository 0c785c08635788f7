# paper_fig8: the paper's comparison (Fig. 8 and its text), reproduced with intervals: its
# three layouts x SAC-SK, SAC, TD3, DDPG, PPO and three ablations x 5 training seeds = 120
# cells, with the paper's reset (train.reset_seed: 0 in each scenario: every training episode
# is episode 0) and settings (gamma 0.92, lr 3e-4 / 1e-3, tau 5e-3, policy every 2 steps,
# automatic temperature from 0.2) at the cpu profile's widths and batch 256.
#
#   MULTISWIPT_RAY_CPUS=2 multiswipt study studies/paper_fig8.yaml --out results/paper_fig8 --backend ray
#
# Stopped (Ctrl-C, SIGTERM, a closed sitting), the same command continues: finished cells are
# kept, a cell stopped mid-training resumes from its last checkpoint (every 1500 steps).
#
# Budget: train.steps = 15000 per cell (500 episodes of 30 slots; learning from step 5000, the
# presets' learning_starts), a tenth of the paper's, whose curves converge "beyond 5000
# iterations" (5000 episodes = 150000 steps). The full budget, on bigger hardware:
#   multiswipt study studies/paper_fig8.yaml --set train.steps=150000 --out results/paper_fig8_full
#
# How it was sized (this project's 2-core machine, shared with other work, nice 15): one cell
# per algorithm on paper_uniform at 900 steps, learning from step 300 (600 learning steps),
# gave training times of sac_sk 32.7 s, sac 7.1, td3 5.0, ddpg 4.0, ppo 0.4, sac_sk_w1 11.1,
# sru_mlp 39.3, kan_only 12.1 s: per learning step 54.5, 11.8, 8.3, 6.7, 18.5, 65.6, 20.2 ms
# for the seven off-policy learners (sum 185.6 ms), about 0.5 ms per step for PPO.
# At S steps each off-policy cell makes S - 5000 learning steps; 3 layouts x 5 seeds = 15 cells
# per algorithm:
#   15 x 0.1856 s x (15000 - 5000) = 27840 s, + PPO 15 x 15000 x 0.5 ms = 110 s,
#   + about 5 s per cell of start-up, evaluation and checkpoints x 120 = 600 s
#   = 28550 s of one process = 4.0 h on two processes (--backend ray, two Ray workers),
# which leaves a 1.5x margin for a shared machine inside about 6 hours. (1000 episodes per
# cell, S = 30000, would take about 10 h here.)
#
# Measured in the shipped run (results/paper_fig8, cells.csv's train_wall_s; each configuration's
# five seeds as one batch, two Ray workers): one layout took sac_sk 2302-2345 s, sac 414-427,
# td3 317, ddpg 252-274, ppo 6, sac_sk_w1 695-730, sru_mlp 1754-2011, kan_only 307-508 s, about
# 6200 s of one worker per layout, 5.2 h for the study. The study's wall time was 3 h 53 min in
# 7 parts (report.md), the machine shared with other work in most of them. On an idle machine
# 6 h on two workers would hold about S = 28000 (--set train.steps=28000, 930 episodes).
#
# Measured (results/paper_fig8, paper_uniform, each configuration's 5 seeds as one batch, two
# Ray workers on a machine shared with other work): training took sac_sk 2345 s, sac 414,
# td3 317, ddpg 252, ppo 5 x 6, sac_sk_w1 730, kan_only 307 s; sru_mlp is about 1.2x sac_sk
# (the sizing above), so about 2800 s. That is about 7200 s of one worker per layout, 6 h for
# the three layouts in one process, and about 3.5 h on two workers (the SAC-SK and SRU-MLP
# batches, 40 to 47 minutes each, are the longest tasks).
name: paper_fig8
scenarios: [paper_uniform, paper_clustered, paper_asymmetric]
algorithms: [sac_sk, sac, td3, ddpg, ppo, sac_sk_w1, sru_mlp, kan_only]
variants:
  # Ablations the paper does not have (which part of SAC-SK carries a gain?), at the cpu
  # profile's widths: actor SRU 1x64 -> 64, 64; critics SRU 1x64 -> 64 -> Q.
  sac_sk_w1:                 # SAC-SK without memory: the SRU sees one observation
    algorithm: sac_sk
    hyperparameters: {window: 1}
  sru_mlp:                   # the SRU over the episode so far, then ReLU layers (no KAN)
    algorithm: sac
    hyperparameters: {network: sru_mlp, window: null, actor_kan: [64, 64], critic_kan: [64]}
  kan_only:                  # KAN layers on the newest observation (no SRU)
    algorithm: sac
    hyperparameters: {network: kan, window: 1, actor_kan: [64, 64], critic_kan: [64],
                      critic_head: kan}
seeds: 5
agent: {profile: cpu}
train: {steps: 15000, eval_interval: 0, checkpoint_interval: 1500}
