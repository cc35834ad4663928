id: ladder_cracker_box_edge
object: 003_cracker_box
position_m: [-0.2105, 0.014, 0.0]
rpy_deg: [0.0, 90.0, 0.0]     # lying on its 21 x 16 cm face, 7 cm high, its 21 cm length along x
rest_on_m: 0.0
boxes:
  - {name: table, center_m: [-0.5, 0.0, -0.05], size_m: [1.0, 1.0, 0.1]}
note: >-
  A rung between the sanity scenes and the paper's: a training object (the cracker box) lying flat
  with its end flush with a table edge at x = 0, the ruler and cardboard scenes' pregrasp with an
  object the models were trained on. Where it lies the datagen seed search certifies no grasp
  (its 16 and 21 cm sides are wider than a hand spans, and its bottom is on the table); slid 4 or
  8 cm over the edge it finds one, and the generator completes 20 of 20 from that grasp's thumb
  and index (`pregrasp plan-probe --conditions-from certified`).
