# expect: physics.altitudee_m: unknown key (did you mean altitude_m?)
physics:
  altitudee_m: 5.0
