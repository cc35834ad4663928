id: strip_long
mesh: {source: procedural, shape: box, extents_m: [0.4, 0.03, 0.002]}
mass_kg: 0.03
friction_mu: 0.5
collision: hull
note: A training strip thinner than any YCB object (a slat, a thin rule); no scene uses it.
