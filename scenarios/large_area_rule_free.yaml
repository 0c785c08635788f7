# large_area_rule_free: the main job's fleet with no rule inside it. The same 300 m x 300 m area,
# 52 terminals in six uneven groups plus a sparse background, partitioned by k-means into six
# clusters, one UAV each, all flown by ONE shared SAC-SK policy. Each slot each UAV chooses to
# hover or to fly to one terminal of its cluster (the pointer); a set encoder reads every
# terminal with one network, one self-attention block lets each terminal's score see the others',
# and discrete SAC learns a Q-value per choice. It learns from its own episodes alone: no rule's
# move, target, episodes or fallback. docs/AGENTS.md ("The rule-free pointer fleet") measures
# each setting below on the validation seeds 20000-20049 (this file is e58's configuration).
name: large_area
seed: 7                      # scenario seed: k-means and every cluster's random stream

physics:
  horizon_slots: 30          # T = 30 slots of 1 s, as in the paper

layout:
  kind: blobs                # Gaussian groups of uneven size + uniform background
  area_m: [-150, -150, 150, 150]
  blob_counts: [14, 10, 8, 6, 5, 4]
  blob_std_m: 7.0
  n_background: 5
  min_spacing_m: 2.0
  seed: 11                   # positions and initial batteries

fleet:
  n_uavs: 6                  # one UAV per k-means cluster
  clustering: kmeans
  start: centre              # each UAV starts at its cluster's centre
  region_margin_m: 5.0       # each flight region: the cluster's bounding box grown by 5 m

observation:
  mode: rich                 # time left, own position, the cluster's terminals (padded, masked)

action:
  mode: velocity             # a flight is a velocity over v_max (straight at a terminal)
  snap: slot                 # the pointer: choice 0 hovers, choice 1 + j flies at the terminal in
                             # observation slot j (arriving exactly within v_max tau)

agent:
  algorithm: sac_sk
  sharing: shared            # one learner over every UAV's transitions
  profile: cpu               # actor SRU 1x64 -> KAN (64, 64), critics SRU 1x64 -> KAN 64 -> KAN -> Q, batch 256
  hyperparameters:
    set_encoder: true        # one network for every terminal slot, attention-pooled
    set_attention: 1         # one self-attention block over the terminals (e55: the best mean of
                             # the 3000-step rows with e48's target)
    policy_head: categorical # discrete SAC over the choices, a Q-value per choice
    entropy_ratio: 0.1       # target entropy: 0.1 x log(number of valid choices) (e48, e56)
    learning_starts: 3000    # transitions (all UAVs together) of uniform random choices first
    reward_scale: 0.01       # rewards of hundreds per slot -> Q-values of tens
    window: 1                # the SRU reads the newest observation (it shows batteries and tasks)

train:
  steps: 6000                # env steps per UAV (200 episodes; 36000 transitions in all): at 3000
                             # every setting stayed 0.6 % or more below triage on return (e45-e57),
                             # at 6000 it is level (e58)
  eval_interval: 3000        # a short deterministic evaluation on validation seeds 20000-20001
  eval_episodes: 2
  checkpoint_interval: 6000
  seed: 0

eval:
  episodes: 50               # test seeds 10000 .. 10049, the same for the policy and the rules
  seed: 10000
  baselines: [random, hover, greedy, tour, triage, rollout, oracle]
