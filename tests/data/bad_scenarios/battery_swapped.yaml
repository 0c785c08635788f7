# The paper's table as printed: E_max = 5 uJ, E_min = 800 uJ.
# expect: physics.battery_min_j: E_min 0.0008 J must be below battery_max_j 5e-06 J
physics:
  battery_max_j: 0.000005
  battery_min_j: 0.0008
