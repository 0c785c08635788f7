name: paper_fig8
scenarios:
- paper_uniform
algorithms:
- sac_sk
- sac
- td3
- ddpg
- ppo
seeds: 5
agent:
  profile: cpu
  hyperparameters:
    reward_scale: 0.01
train:
  steps: 150000
  eval_interval: 0
  checkpoint_interval: 3000
