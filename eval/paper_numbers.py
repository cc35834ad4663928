"""The paper's published numbers (Chen, Wu and Liu 2023, Tables 1-3): mean (std) over 3 runs
with a budget of 10 paths. None marks a cell the paper reports as failed within budget."""

from __future__ import annotations

TABLE1 = {  # scenario -> ((r_suc mean, std), (N_path mean, std))
    "bookshelf": ((0.917, 0.058), (1.667, 1.155)),
    "plate": ((0.800, 0.050), (1.667, 1.155)),
    "pencil_box": ((0.933, 0.058), (3.667, 2.082)),
    "ruler": ((0.817, 0.144), (3.333, 1.528)),
    "spice_rack": ((0.850, 0.180), (3.000, 1.732)),
    "food_container": ((0.733, 0.340), (2.000, 1.000)),
    "keyboard": ((0.817, 0.076), (1.667, 0.577)),
    "cardboard": ((0.800, 0.229), (1.333, 0.577)),
}

TABLE2 = {  # (scenario, scale) -> (r_suc mean, N_path mean); None: all three runs failed
    ("bookshelf", (1, 1, 1)): (0.917, 1.667), ("keyboard", (1, 1, 1)): (0.816, 1.667),
    ("bookshelf", (0.5, 1, 1)): (0.967, 1.000), ("keyboard", (0.5, 1, 1)): (0.683, 1.333),
    ("bookshelf", (1, 0.5, 1)): None, ("keyboard", (1, 0.5, 1)): (0.816, 2.333),
    ("bookshelf", (1, 1, 0.5)): (0.833, 1.667), ("keyboard", (1, 1, 0.5)): (0.900, 2.333),
    ("bookshelf", (1, 1, 0.02)): (0.500, 2.000), ("keyboard", (1, 1, 0.02)): (0.800, 3.000),
}

TABLE3 = {  # (scenario, variant) -> (r_suc mean, N_path mean); None: infeasible within budget
    ("plate", "full"): (0.800, 1.667), ("food_container", "full"): (0.733, 2.000),
    ("plate", "no_sdf"): (0.583, 5.333), ("food_container", "no_sdf"): (0.450, 2.667),
    ("plate", "no_pretrain"): (0.400, 6.333), ("food_container", "no_pretrain"): None,
}
