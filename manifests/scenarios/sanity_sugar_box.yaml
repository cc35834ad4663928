id: sanity_sugar_box
object: 004_sugar_box
position_m: [0.0, 0.0, 0.0]
rest_on_m: 0.0
boxes:
  - {name: table, center_m: [0.0, 0.0, -0.05], size_m: [1.0, 1.0, 0.1]}
note: >-
  Sanity check, not a paper scene: a training object (a 9 x 4 x 18 cm sugar box) standing free on a
  table, graspable where it stands; a working planner succeeds on it with no pregrasp.
