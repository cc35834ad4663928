id: box_tall
mesh: {source: procedural, shape: box, extents_m: [0.12, 0.2, 0.3]}
mass_kg: 0.8
friction_mu: 0.5
collision: hull
note: A training box taller than any YCB one (a large cereal box); no scene uses it.
