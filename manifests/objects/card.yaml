id: card
mesh: {source: procedural, shape: box, extents_m: [0.2, 0.14, 0.002]}
mass_kg: 0.03
friction_mu: 0.5
collision: hull
note: A training sheet thinner than any YCB object (a postcard, a thin board); no scene uses it.
