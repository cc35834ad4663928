id: ladder
table: main
title: Pregrasps on training objects (no paper table)
seeds: [0, 1, 2]
budget_paths: 10
note: >-
  Training objects placed where they cannot be grasped until they are moved: the step between the
  sanity scenes (graspable where they stand) and the paper scenes (objects never trained on). A
  planner that fails here fails at the pregrasp itself, not at generalising to a new object.
cells:
  - {name: ladder_cracker_box_edge, scenario: ladder_cracker_box_edge}
  - {name: ladder_slab_edge, scenario: ladder_slab_edge}
  - {name: ladder_box_wide_edge, scenario: ladder_box_wide_edge}
