id: ablation
table: ablation
title: Score function ablation (paper Table 3)
seeds: [0, 1, 2]
budget_paths: 10
note: The four score networks ranking the contact graph of the plate and food container scenes.
cells:
  - {name: plate-full, scenario: plate, row: full, score_variant: full}
  - {name: plate-no_sdf, scenario: plate, row: no_sdf, score_variant: no_sdf}
  - {name: plate-no_shape, scenario: plate, row: no_shape, score_variant: no_shape}
  - {name: plate-no_pretrain, scenario: plate, row: no_pretrain, score_variant: no_pretrain}
  - {name: food_container-full, scenario: food_container, row: full, score_variant: full}
  - {name: food_container-no_sdf, scenario: food_container, row: no_sdf, score_variant: no_sdf}
  - {name: food_container-no_shape, scenario: food_container, row: no_shape, score_variant: no_shape}
  - {name: food_container-no_pretrain, scenario: food_container, row: no_pretrain, score_variant: no_pretrain}
