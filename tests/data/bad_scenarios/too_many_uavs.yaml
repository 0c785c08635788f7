# expect: fleet.n_uavs: 6 UAVs for 5 terminals
fleet:
  n_uavs: 6
