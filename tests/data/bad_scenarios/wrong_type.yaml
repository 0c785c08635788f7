# expect: physics.altitude_m: Input should be a valid number
physics:
  altitude_m: high
