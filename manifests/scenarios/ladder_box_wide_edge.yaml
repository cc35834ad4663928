id: ladder_box_wide_edge
object: box_wide
position_m: [-0.15, 0.0, 0.0]
rest_on_m: 0.0
boxes:
  - {name: table, center_m: [-0.5, 0.0, -0.05], size_m: [1.0, 1.0, 0.1]}
note: >-
  A rung below the keyboard scene: a wide training box (30 x 22 x 7 cm, box_wide) lying flat with
  its end flush with a table edge at x = 0; wider than a hand spans both ways, so it is grasped
  once slid over the edge (the dataset's lying_edge context holds it a third over).
