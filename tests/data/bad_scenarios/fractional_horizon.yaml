# expect: physics.horizon_slots: Input should be a valid integer
physics:
  horizon_slots: 2.5
