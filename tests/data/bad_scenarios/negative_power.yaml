# expect: physics.uav_transmit_power_w: Input should be greater than 0
physics:
  uav_transmit_power_w: -40.0
