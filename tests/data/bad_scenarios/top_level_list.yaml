# expect: the top level must be a mapping of sections, got list
- physics
- reward
