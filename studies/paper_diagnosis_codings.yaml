# Why SAC-SK stalls in the paper's condition, the labelled deviations (docs/STUDIES.md "Why SAC-SK
# stalls"): SAC-SK at reward scale 0.01 (the levers study's `reward_0p01` row is their base) on
# paper_uniform with the action snapped to a terminal, with the rich observation, and with the
# rich observation and the main job's pointer together; 500 episodes on the training episode
# (train.reset_seed 0), 3 seeds each. The pointer alone cannot be built: it names the rich
# observation's terminal slots, so `snap: terminal` is the discrete-target action that keeps the
# paper's state.
#   multiswipt study studies/paper_diagnosis_codings.yaml --out ~/runs/diagnosis/codings
name: paper_diagnosis_codings
scenarios: [paper_diagnosis/paper_uniform_snap.yaml, paper_diagnosis/paper_uniform_rich.yaml,
            paper_diagnosis/paper_uniform_pointer.yaml]
algorithms: [sac_sk]
seeds: 3
agent: {profile: cpu, hyperparameters: {reward_scale: 0.01}}
train: {steps: 15000, eval_interval: 0, checkpoint_interval: 3000}
