id: sanity_foam_brick
object: 061_foam_brick
position_m: [0.0, 0.0, 0.0]
rest_on_m: 0.0
boxes:
  - {name: table, center_m: [0.0, 0.0, -0.05], size_m: [1.0, 1.0, 0.1]}
note: >-
  Sanity check, not a paper scene: a training object (a 5 x 7.5 x 5 cm foam brick) standing free
  on a table, graspable where it stands; a working planner succeeds on it with no pregrasp.
