# expect: physics.task_probability: Input should be less than or equal to 1
physics:
  task_probability: 1.5
