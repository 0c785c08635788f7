# expect: physics.cycles_per_bit: C*D = 2e+09 cycles exceeds tau*f_i = 1e+09
physics:
  cycles_per_bit: 2.0e+6
