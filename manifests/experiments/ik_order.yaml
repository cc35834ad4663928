id: ik_order
table: ik_order
title: Keyframe order of the hand-motion solve (paper Section 5.5)
seeds: [0, 1, 2]
budget_paths: 10
note: The same plans with the hand motion solved from the grasp backwards (reverse) or from the start forwards.
cells:
  - {name: bookshelf-reverse, scenario: bookshelf, motion_order: reverse}
  - {name: bookshelf-forward, scenario: bookshelf, motion_order: forward}
  - {name: ruler-reverse, scenario: ruler, motion_order: reverse}
  - {name: ruler-forward, scenario: ruler, motion_order: forward}
  - {name: keyboard-reverse, scenario: keyboard, motion_order: reverse}
  - {name: keyboard-forward, scenario: keyboard, motion_order: forward}
  - {name: cardboard-reverse, scenario: cardboard, motion_order: reverse}
  - {name: cardboard-forward, scenario: cardboard, motion_order: forward}
  - {name: plate-reverse, scenario: plate, motion_order: reverse}
  - {name: plate-forward, scenario: plate, motion_order: forward}
  - {name: food_container-reverse, scenario: food_container, motion_order: reverse}
  - {name: food_container-forward, scenario: food_container, motion_order: forward}
  - {name: spice_rack-reverse, scenario: spice_rack, motion_order: reverse}
  - {name: spice_rack-forward, scenario: spice_rack, motion_order: forward}
  - {name: pencil_box-reverse, scenario: pencil_box, motion_order: reverse}
  - {name: pencil_box-forward, scenario: pencil_box, motion_order: forward}
