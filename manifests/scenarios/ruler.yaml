id: ruler
object: ruler
position_m: [-0.18, 0.0, 0.0]
rest_on_m: 0.0
boxes:
  - {name: table, center_m: [-0.5, 0.0, -0.05], size_m: [1.0, 1.0, 0.1]}
note: A ruler (0.36 x 0.028 x 0.002) lying flat with its end flush with the table edge at x = 0.
