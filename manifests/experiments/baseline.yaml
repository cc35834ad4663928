id: baseline
table: baseline
title: Direct grasp without pregrasp (baseline)
seeds: [0, 1, 2]
note: The top-ranked thumb-index node of the contact graph at the initial pose, completed to a five-finger grasp and checked in the scene; no MPPI, one path.
cells:
  - {name: bookshelf, scenario: bookshelf, baseline: true}
  - {name: ruler, scenario: ruler, baseline: true}
  - {name: keyboard, scenario: keyboard, baseline: true}
  - {name: cardboard, scenario: cardboard, baseline: true}
  - {name: plate, scenario: plate, baseline: true}
  - {name: food_container, scenario: food_container, baseline: true}
  - {name: spice_rack, scenario: spice_rack, baseline: true}
  - {name: pencil_box, scenario: pencil_box, baseline: true}
