# expect: physic: unknown key (did you mean physics?)
physic:
  altitude_m: 5.0
