# expect: not valid YAML at line 5
physics:
  altitude_m: 5.0
  slot_s: 1.0
   horizon_slots: 30
reward: {}
