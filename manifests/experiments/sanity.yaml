id: sanity
table: main
title: Sanity scenes (no paper table)
seeds: [0, 1, 2]
budget_paths: 10
note: >-
  Training objects standing free on a table, graspable where they stand. No pregrasp is needed,
  so a working planner succeeds here; the paper scenes mean little until it does.
cells:
  - {name: sanity_cracker_box, scenario: sanity_cracker_box}
  - {name: sanity_foam_brick, scenario: sanity_foam_brick}
  - {name: sanity_sugar_box, scenario: sanity_sugar_box}
