# paper_uniform with both labelled deviations (studies/paper_diagnosis_codings.yaml): the rich
# observation and the rule-free pointer of the main job (each slot: hover, or fly to one terminal),
# learned as the main job learns it (set encoder, one self-attention block, discrete SAC).
name: paper_uniform_pointer
seed: 0

physics:
  altitude_m: 5.0            # the table's H (the text's 10 m is the "paper_text" preset)
  horizon_slots: 30

layout:
  kind: paper
  preset: uniform
  seed: 0                    # initial batteries, uniform in [0.25, 0.75] E_max

fleet:
  n_uavs: 1
  start: depot               # the origin, as in the paper
  depot_m: [0.0, 0.0]

observation:
  mode: rich                 # deviation 1: time left, own position, every terminal (offset,
                             # battery, tasks) in place of the paper's (x_u, y_u)

action:
  mode: velocity             # deviation 2: the pointer (choice 0 hovers, 1 + j flies at the
  snap: slot                 # terminal in observation slot j), as the main job
agent:
  algorithm: sac_sk
  sharing: shared            # one UAV: shared and independent are the same
  profile: paper
  hyperparameters: {set_encoder: true, set_attention: 1, policy_head: categorical,
                    entropy_ratio: 0.1, window: 1}   # the main job's learner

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
