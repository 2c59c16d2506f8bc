# Stricter verification: hold longer, then tug harder (2 x the object's weight) in six directions.
verify:
  hold_time: 1.5          # [s]
  tugs: [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]]
  tug_force: 2.0          # [weights]
