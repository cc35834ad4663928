id: bookshelf
object: book
position_m: [0.0, 0.0, 0.0]
rpy_deg: [0.0, 90.0, 0.0]     # standing on its edge, thin side along x
rest_on_m: 0.0
boxes:
  - {name: shelf, center_m: [0.0, 0.0, -0.05], size_m: [1.0, 1.0, 0.1]}
  - {name: left_book, center_m: [-0.055, 0.0, 0.2], size_m: [0.05, 0.4, 0.4]}
  - {name: right_book, center_m: [0.055, 0.0, 0.2], size_m: [0.05, 0.4, 0.4]}
  - {name: back_wall, center_m: [0.0, 0.215, 0.25], size_m: [0.6, 0.02, 0.5]}
note: A book standing between two neighbours 5 mm away on each side, its back against a wall; only its top edge and front face are exposed.
