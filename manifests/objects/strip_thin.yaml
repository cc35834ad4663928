id: strip_thin
mesh: {source: procedural, shape: box, extents_m: [0.32, 0.034, 0.0015]}
mass_kg: 0.02
friction_mu: 0.5
collision: hull
note: A training strip thinner than any YCB object (a slat, a thin rule); no scene uses it.
