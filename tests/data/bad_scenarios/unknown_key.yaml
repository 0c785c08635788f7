# expect: physics.altitudee_m: unknown key
physics:
  altitudee_m: 5.0
