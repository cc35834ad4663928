id: topple
table: main
title: The spice rack along a hand-picked topple path (no paper table)
seeds: [0, 1, 2, 3, 4, 5]
budget_paths: 1
note: >-
  The planner's graph does not rank this path (the learned score is about 0 at every node in
  context), so it is given: the index finger on the bottle's top tips it off the back wall, the
  thumb on the upper half of its back pushes it over, and in the last stage a finger on that half,
  which then faces up, holds the bottle lying on the shelf. Everything after the path is the
  planner's own: MPPI (with its contact modes), the completion, the certification. The knot
  offsets turn with the bottle (plan.knot_frame: object); stages of 100 steps and 100 settle
  steps leave time for the fall, and the ramped drag noise makes MPPI try pushes that tip it.
cells:
  - name: spice_rack-topple
    scenario: spice_rack
    path: [[10, 31], [10, 31], [10, 10]]
    plan:
      knot_frame: object
      steps_per_stage: 100
      settle_steps: 100
      mppi: {drag_m: 0.08}
