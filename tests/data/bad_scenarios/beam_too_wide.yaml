# expect: physics.beamwidth_rad: 1.6 rad is outside (0, pi/2)
physics:
  beamwidth_rad: 1.6
