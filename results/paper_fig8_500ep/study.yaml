name: paper_fig8
scenarios:
- paper_uniform
- paper_clustered
- paper_asymmetric
algorithms:
- sac_sk
- sac
- td3
- ddpg
- ppo
- sac_sk_w1
- sru_mlp
- kan_only
variants:
  sac_sk_w1:
    algorithm: sac_sk
    hyperparameters:
      window: 1
  sru_mlp:
    algorithm: sac
    hyperparameters:
      network: sru_mlp
      window: null
      actor_kan:
      - 64
      - 64
      critic_kan:
      - 64
  kan_only:
    algorithm: sac
    hyperparameters:
      network: kan
      window: 1
      actor_kan:
      - 64
      - 64
      critic_kan:
      - 64
      critic_head: kan
seeds: 5
agent:
  profile: cpu
train:
  steps: 15000
  eval_interval: 0
  checkpoint_interval: 1500
