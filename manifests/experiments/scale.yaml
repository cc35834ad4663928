id: scale
table: scale
title: Object scale (paper Table 2)
seeds: [0, 1, 2]
budget_paths: 10
note: Per-axis object scale (object frame, multiplied with the scenario's scale) in the bookshelf and keyboard scenes.
cells:
  - {name: bookshelf-1x1x1, scenario: bookshelf, row: "1x1x1", object_scale: [1, 1, 1]}
  - {name: bookshelf-0.5x1x1, scenario: bookshelf, row: "0.5x1x1", object_scale: [0.5, 1, 1]}
  - {name: bookshelf-1x0.5x1, scenario: bookshelf, row: "1x0.5x1", object_scale: [1, 0.5, 1]}
  - {name: bookshelf-1x1x0.5, scenario: bookshelf, row: "1x1x0.5", object_scale: [1, 1, 0.5]}
  - {name: bookshelf-1x1x0.02, scenario: bookshelf, row: "1x1x0.02", object_scale: [1, 1, 0.02]}
  - {name: keyboard-1x1x1, scenario: keyboard, row: "1x1x1", object_scale: [1, 1, 1]}
  - {name: keyboard-0.5x1x1, scenario: keyboard, row: "0.5x1x1", object_scale: [0.5, 1, 1]}
  - {name: keyboard-1x0.5x1, scenario: keyboard, row: "1x0.5x1", object_scale: [1, 0.5, 1]}
  - {name: keyboard-1x1x0.5, scenario: keyboard, row: "1x1x0.5", object_scale: [1, 1, 0.5]}
  - {name: keyboard-1x1x0.02, scenario: keyboard, row: "1x1x0.02", object_scale: [1, 1, 0.02]}
