# Why SAC-SK stalls in the paper's condition (issue 41, docs/STUDIES.md "Why SAC-SK stalls"):
# the faithful levers, which the paper leaves open, one at a time on SAC-SK as the 500-episode
# study trains it (paper_uniform, train.reset_seed 0: every training episode is episode 0; the
# cpu profile; 500 episodes), 3 seeds each, scored first on that training episode. `sac_sk` is
# the baseline row, re-run here at this commit beside the levers (the 500-episode study's cells
# came from older commits). The labelled deviations from the paper's coding are
# studies/paper_diagnosis_codings.yaml.
#   multiswipt study studies/paper_diagnosis.yaml --out ~/runs/diagnosis/levers
name: paper_diagnosis
scenarios: [paper_uniform]
algorithms: [sac_sk, reward_0p01, alpha_fixed, entropy_low, starts_1000, n_step_3, gamma_0p99, window_1]
variants:
  reward_0p01: {algorithm: sac_sk, hyperparameters: {reward_scale: 0.01}}   # the 150000-step study's scale
  alpha_fixed: {algorithm: sac_sk, hyperparameters: {autotune: false, alpha: 0.05}}
  entropy_low: {algorithm: sac_sk, hyperparameters: {target_entropy: -6.0}}  # default -|A| = -2
  starts_1000: {algorithm: sac_sk, hyperparameters: {learning_starts: 1000}} # default 5000: 167 episodes
  n_step_3: {algorithm: sac_sk, hyperparameters: {n_step: 3}}
  gamma_0p99: {algorithm: sac_sk, hyperparameters: {gamma: 0.99}}            # the paper's 0.92
  window_1: {algorithm: sac_sk, hyperparameters: {window: 1}}                # default: the whole episode
seeds: 3
agent: {profile: cpu}
train: {steps: 15000, eval_interval: 0, checkpoint_interval: 3000}
