id: ladder_placed
table: main
title: Pregrasps on training objects, with a last placement and drag noise (no paper table)
seeds: [0, 1, 2]
budget_paths: 10
note: >-
  The ladder scenes with two additions to the planner, both ours: plan.final_placement 3 (where a
  path's own final contacts complete nothing, the placements one more stage allows, ranked by the
  score at the reached pose) and MPPI's ramped drag noise (plan.mppi.drag_m 0.08 m), which gives
  the rollouts pushes long enough to slide an object centimetres. Measured with the score fitted
  on the four label sets (make poses-round); the ladder experiment is the same scenes without them.
cells:
  - {name: ladder_cracker_box_edge, scenario: ladder_cracker_box_edge, plan: {final_placement: 3, mppi: {drag_m: 0.08}}}
  - {name: ladder_slab_edge, scenario: ladder_slab_edge, plan: {final_placement: 3, mppi: {drag_m: 0.08}}}
  - {name: ladder_box_wide_edge, scenario: ladder_box_wide_edge, plan: {final_placement: 3, mppi: {drag_m: 0.08}}}
