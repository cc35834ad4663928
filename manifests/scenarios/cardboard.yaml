id: cardboard
object: cardboard
position_m: [-0.12, 0.0, 0.0]
rest_on_m: 0.0
boxes:
  - {name: table, center_m: [-0.5, 0.0, -0.05], size_m: [1.0, 1.0, 0.1]}
note: A flat cardboard sheet (0.24 x 0.4 x 0.002) flush with the table edge at x = 0.
