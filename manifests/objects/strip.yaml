id: strip
mesh: {source: procedural, shape: box, extents_m: [0.3, 0.04, 0.003]}
mass_kg: 0.03
friction_mu: 0.5
collision: hull
note: A training strip thinner than any YCB object (a slat, a thin rule); no scene uses it.
