id: slab_large
mesh:
  source: procedural
  shape: box
  extents_m: [0.3, 0.5, 0.04]
mass_kg: 1.0
friction_mu: 0.5
collision: hull
note: A training object larger than any YCB one (a board or a big book); no scene uses it.
