# expect: layout.coords_m: kind 'explicit' needs a non-empty list
layout:
  kind: explicit
