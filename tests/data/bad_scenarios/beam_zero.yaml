# expect: physics.beamwidth_rad: 0.0 rad is outside (0, pi/2)
physics:
  beamwidth_rad: 0
