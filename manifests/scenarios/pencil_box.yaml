id: pencil_box
object: marker
position_m: [0.0, 0.0, 0.0]
rpy_deg: [0.0, 90.0, 0.0]     # lying, axis along x
rest_on_m: 0.0
boxes:
  - {name: floor, center_m: [0.0, 0.0, -0.01], size_m: [0.4, 0.2, 0.02]}
  - {name: left_wall, center_m: [0.0, -0.0205, 0.0125], size_m: [0.24, 0.01, 0.025]}
  - {name: right_wall, center_m: [0.0, 0.0205, 0.0125], size_m: [0.24, 0.01, 0.025]}
  - {name: end_wall, center_m: [0.108, 0.0, 0.0125], size_m: [0.01, 0.05, 0.025]}
note: A marker (r 0.0125, length 0.2) lying in a groove, walls 3 mm from it on both sides and an end wall 3 mm past its tip.
