# expect: eval.baselines: unknown baseline 'oracle'
eval:
  baselines: [greedy, oracle]
