id: cylinder_tall
mesh: {source: procedural, shape: cylinder, radius_m: 0.035, height_m: 0.26}
mass_kg: 0.4
friction_mu: 0.5
collision: hull
note: A training cylinder taller than any YCB one (a bottle); no scene uses it.
