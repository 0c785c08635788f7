# paper_clustered: one UAV over five terminals in a 40 m x 40 m area, with the paper's settings
# (Table II, with the E_min/E_max swap corrected; H = 5 m, beta = pi/6, T = 30 slots of 1 s).
# Layout: the paper's "seed 3" layout: a tight group of terminals plus one far outlier.
# The UAV starts at the origin and observes only its own position (the paper's state).
# Training uses the paper's SAC-SK settings (profile "paper": gamma 0.92, batch 1024, actor SRU
# 1x128 -> KAN 256-256, critics SRU 2x128 -> KAN 128-128); the paper's curves converge after
# about 5,000 episodes. That is slow on a CPU: for a quick look use
#   multiswipt run scenarios/paper_clustered.yaml --set agent.profile=cpu --set train.steps=30000
name: paper_clustered
seed: 0

physics:
  altitude_m: 5.0            # the table's H (the text's 10 m is the "paper_text" preset)
  horizon_slots: 30

layout:
  kind: paper
  preset: clustered
  seed: 0                    # initial batteries, uniform in [0.25, 0.75] E_max

fleet:
  n_uavs: 1
  start: depot               # the origin, as in the paper
  depot_m: [0.0, 0.0]

observation:
  mode: paper                # s_t = (x_u, y_u), scaled to [-1, 1] over the flight region

agent:
  algorithm: sac_sk
  sharing: shared            # one UAV: shared and independent are the same
  profile: paper
  hyperparameters: {}        # e.g. {actor_lr: 3.0e-5} for the text's best actor rate

train:
  steps: 150000              # 5,000 episodes of 30 slots
  eval_interval: 15000       # a deterministic evaluation every 500 episodes
  eval_episodes: 2
  checkpoint_interval: 15000
  seed: 0
  reset_seed: 0              # the paper's reset (Algorithm 1): every training episode is episode 0

eval:
  episodes: 10
  seed: 10000
  baselines: [random, hover, greedy, tour, triage, oracle]
