# expect: layout.area_m: [20.0, -20.0, -20.0, 20.0] is not (x_min, y_min, x_max, y_max)
layout:
  area_m: [20, -20, -20, 20]
