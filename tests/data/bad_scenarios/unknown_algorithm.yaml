# expect: agent.algorithm: unknown algorithm 'sac_kan'
agent:
  algorithm: sac_kan
