id: spice_rack
object: water_bottle
position_m: [0.0, 0.0, 0.0]
rest_on_m: 0.0
boxes:
  - {name: shelf, center_m: [0.0, 0.0, -0.02], size_m: [0.6, 0.4, 0.04]}
  - {name: left_neighbour, center_m: [-0.075, 0.0, 0.11], size_m: [0.06, 0.082, 0.22]}
  - {name: right_neighbour, center_m: [0.075, 0.0, 0.11], size_m: [0.06, 0.082, 0.22]}
  - {name: back_wall, center_m: [0.0, 0.056, 0.15], size_m: [0.6, 0.02, 0.3]}
  - {name: shelf_above, center_m: [0.0, 0.0, 0.26], size_m: [0.6, 0.4, 0.02]}
note: A water bottle (r 0.041, h 0.22) between neighbours centred 0.075 m to each side, a back wall 5 mm behind and a shelf 3 cm above.
