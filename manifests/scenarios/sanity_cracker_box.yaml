id: sanity_cracker_box
object: 003_cracker_box
position_m: [0.0, 0.0, 0.0]
rest_on_m: 0.0
boxes:
  - {name: table, center_m: [0.0, 0.0, -0.05], size_m: [1.0, 1.0, 0.1]}
note: >-
  Sanity check, not a paper scene: a training object standing free on a table, graspable where it
  stands, so the planner should succeed with no pregrasp at all; the paper scenes mean little
  until it does (experiment `sanity` runs it).
