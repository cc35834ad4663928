id: keyboard
object: keyboard
position_m: [-0.12, 0.0, 0.0]
rest_on_m: 0.0
boxes:
  - {name: shelf, center_m: [-0.3, 0.0, -0.02], size_m: [0.6, 1.0, 0.04]}
  - {name: back_wall, center_m: [-0.255, 0.0, 0.2], size_m: [0.02, 1.0, 0.4]}
note: A keyboard (0.24 x 0.72 x 0.06) on a shelf, flush with the shelf's front edge at x = 0, a wall 5 mm behind it.
