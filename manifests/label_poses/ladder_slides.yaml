id: ladder_slides
scenarios: [ladder_cracker_box_edge, ladder_slab_edge, ladder_box_wide_edge]
note: >-
  The ladder scenes' objects slid straight over the table edge (+x) 1 to 12 cm, and every 2 cm
  also turned 8 degrees either way about the vertical: the states a push along the table reaches
  on the way to the grasps that exist 4-8 cm over the edge. Their states in plan runs are all
  zeros (the objects hardly moved), so these are the labels that say where to push; with
  --certified the grasps the seed search certifies there give positives the score's picks miss.
  Training objects only: the paper scenes stay held out.
poses:
  - {label: x1, move_m: [0.01, 0.0, 0.0]}
  - {label: x2, move_m: [0.02, 0.0, 0.0]}
  - {label: x3, move_m: [0.03, 0.0, 0.0]}
  - {label: x4, move_m: [0.04, 0.0, 0.0]}
  - {label: x5, move_m: [0.05, 0.0, 0.0]}
  - {label: x6, move_m: [0.06, 0.0, 0.0]}
  - {label: x7, move_m: [0.07, 0.0, 0.0]}
  - {label: x8, move_m: [0.08, 0.0, 0.0]}
  - {label: x9, move_m: [0.09, 0.0, 0.0]}
  - {label: x10, move_m: [0.1, 0.0, 0.0]}
  - {label: x11, move_m: [0.11, 0.0, 0.0]}
  - {label: x12, move_m: [0.12, 0.0, 0.0]}
  - {label: x2l, move_m: [0.02, 0.0, 0.0], turn_deg: [0.0, 0.0, 8.0]}
  - {label: x2r, move_m: [0.02, 0.0, 0.0], turn_deg: [0.0, 0.0, -8.0]}
  - {label: x4l, move_m: [0.04, 0.0, 0.0], turn_deg: [0.0, 0.0, 8.0]}
  - {label: x4r, move_m: [0.04, 0.0, 0.0], turn_deg: [0.0, 0.0, -8.0]}
  - {label: x6l, move_m: [0.06, 0.0, 0.0], turn_deg: [0.0, 0.0, 8.0]}
  - {label: x6r, move_m: [0.06, 0.0, 0.0], turn_deg: [0.0, 0.0, -8.0]}
  - {label: x8l, move_m: [0.08, 0.0, 0.0], turn_deg: [0.0, 0.0, 8.0]}
  - {label: x8r, move_m: [0.08, 0.0, 0.0], turn_deg: [0.0, 0.0, -8.0]}
  - {label: x10l, move_m: [0.1, 0.0, 0.0], turn_deg: [0.0, 0.0, 8.0]}
  - {label: x10r, move_m: [0.1, 0.0, 0.0], turn_deg: [0.0, 0.0, -8.0]}
  - {label: x12l, move_m: [0.12, 0.0, 0.0], turn_deg: [0.0, 0.0, 8.0]}
  - {label: x12r, move_m: [0.12, 0.0, 0.0], turn_deg: [0.0, 0.0, -8.0]}
