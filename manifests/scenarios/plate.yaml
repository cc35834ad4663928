id: plate
object: dinner_plate
position_m: [0.0, 0.0, 0.0]
rest_on_m: 0.0
boxes:
  - {name: table, center_m: [0.0, 0.0, -0.05], size_m: [1.0, 1.0, 0.1]}
note: A dinner plate (0.39 m across, 0.037 m high) on a table.
