name: reward_scale
scenarios:
- paper_uniform
algorithms:
- sac_sk_r1
- sac_sk_r0p1
- sac_sk_r0p01
- sac_sk_r0p001
- sac_r1
- sac_r0p1
- sac_r0p01
- sac_r0p001
variants:
  sac_sk_r1:
    algorithm: sac_sk
    hyperparameters:
      reward_scale: 1.0
  sac_sk_r0p1:
    algorithm: sac_sk
    hyperparameters:
      reward_scale: 0.1
  sac_sk_r0p01:
    algorithm: sac_sk
    hyperparameters:
      reward_scale: 0.01
  sac_sk_r0p001:
    algorithm: sac_sk
    hyperparameters:
      reward_scale: 0.001
  sac_r1:
    algorithm: sac
    hyperparameters:
      reward_scale: 1.0
  sac_r0p1:
    algorithm: sac
    hyperparameters:
      reward_scale: 0.1
  sac_r0p01:
    algorithm: sac
    hyperparameters:
      reward_scale: 0.01
  sac_r0p001:
    algorithm: sac
    hyperparameters:
      reward_scale: 0.001
seeds:
- 100
- 101
- 102
agent:
  profile: cpu
train:
  steps: 15000
  eval_interval: 0
  checkpoint_interval: 1500
