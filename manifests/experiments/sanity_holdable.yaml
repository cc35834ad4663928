id: sanity_holdable
table: main
title: Sanity scenes, completions that must also hold the object's weight (no paper table)
seeds: [0, 1, 2]
budget_paths: 10
note: >-
  The sanity scenes with a stricter certificate than the paper's, ours: a completion passes only
  if its contacting fingers can also hold the object's weight with at most 15 N a fingertip
  (plan.completion_check.max_holding_force_N; the wrench test's friction and minimum normal
  force). r_suc then counts grasps a hand could lift the object with as certified; the sanity
  experiment is the same scenes with the paper's check.
cells:
  - {name: sanity_cracker_box, scenario: sanity_cracker_box, plan: {completion_check: {max_holding_force_N: 15.0}}}
  - {name: sanity_foam_brick, scenario: sanity_foam_brick, plan: {completion_check: {max_holding_force_N: 15.0}}}
  - {name: sanity_sugar_box, scenario: sanity_sugar_box, plan: {completion_check: {max_holding_force_N: 15.0}}}
