id: main
table: main
title: Main table (paper Table 1)
seeds: [0, 1, 2]
budget_paths: 10
note: The eight scenes with the full score function; r_suc and N_path, mean (std) over seeds.
cells:
  - {name: bookshelf, scenario: bookshelf}
  - {name: ruler, scenario: ruler}
  - {name: keyboard, scenario: keyboard}
  - {name: cardboard, scenario: cardboard}
  - {name: plate, scenario: plate}
  - {name: food_container, scenario: food_container}
  - {name: spice_rack, scenario: spice_rack}
  - {name: pencil_box, scenario: pencil_box}
