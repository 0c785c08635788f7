# expect: eval.baselines: unknown baseline 'optimal'
eval:
  baselines: [greedy, optimal]
