id: food_container
object: food_container
position_m: [0.0, 0.0, 0.0]
rest_on_m: 0.0
boxes:
  - {name: table, center_m: [0.0, 0.0, -0.05], size_m: [1.0, 1.0, 0.1]}
note: A food container (0.2 x 0.4 x 0.1) on a table; too wide for the hand's span in its lying pose.
