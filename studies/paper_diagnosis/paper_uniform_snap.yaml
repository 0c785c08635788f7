# paper_uniform with one labelled deviation from the paper's coding (studies/paper_diagnosis_codings.yaml):
# the action's point is snapped to the nearest terminal (action.snap: terminal), so a flight ends
# on a terminal, not within 2.89 m of one or past it. The state is still the paper's position.
name: paper_uniform_snap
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
  mode: paper                # s_t = (x_u, y_u), scaled to [-1, 1] over the flight region

action:
  snap: terminal             # the deviation: the point the action reaches, snapped to the nearest
                             # terminal (arriving exactly within v_max tau)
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
