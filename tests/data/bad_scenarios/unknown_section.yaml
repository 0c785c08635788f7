# expect: physic: unknown key
physic:
  altitude_m: 5.0
