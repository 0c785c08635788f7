# expect: observation.mode: Input should be 'paper' or 'rich'
observation:
  mode: full
