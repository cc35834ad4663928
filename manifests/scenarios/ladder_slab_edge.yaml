id: ladder_slab_edge
object: slab_large
position_m: [-0.15, 0.0, 0.0]
rest_on_m: 0.0
boxes:
  - {name: table, center_m: [-0.5, 0.0, -0.05], size_m: [1.0, 1.0, 0.1]}
note: >-
  A rung below the cardboard scene: a training board (30 x 50 x 4 cm, slab_large) lying flat with
  its 30 cm side's end flush with a table edge at x = 0. Its 30 and 50 cm sides are wider than a
  hand spans and its bottom is on the table, so it must be slid over the edge first; the dataset
  holds it a third over an edge (the lying_edge context).
