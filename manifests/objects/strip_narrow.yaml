id: strip_narrow
mesh: {source: procedural, shape: box, extents_m: [0.24, 0.025, 0.002]}
mass_kg: 0.015
friction_mu: 0.5
collision: hull
note: A training strip thinner than any YCB object (a slat, a thin rule); no scene uses it.
