id: box_wide
mesh: {source: procedural, shape: box, extents_m: [0.3, 0.22, 0.07]}
mass_kg: 0.6
friction_mu: 0.5
collision: hull
note: A training box wider than any YCB one (a board game, a shallow crate); no scene uses it.
