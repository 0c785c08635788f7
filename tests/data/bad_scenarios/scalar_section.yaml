# expect: physics: Input should be a valid dictionary
physics: 3
