"""The paper's published numbers (Chen, Wu and Liu 2023, Tables 1-3): mean (std) over 3 runs
with a budget of 10 paths, as printed. None marks a cell the paper reports as failed within
budget (Table 2 "NA*": all three runs failed; Table 3 "NA": infeasible within budget).

Notes on the source: Table 2 prints keyboard [1,1,1] as 0.816 (0.076) where Table 1 prints
0.817; both are kept as printed. Section 5.4's text names a "No Shape" variant and the marker
scene, but Table 3 lists "No SDF" and "No pretrain" on the plate and food container scenes; the
table is what is kept here (no paper numbers exist for ``no_shape``).
"""

from __future__ import annotations

MS = tuple[float, float]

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

TABLE2: dict[tuple[str, tuple[float, float, float]], tuple[MS, MS] | None] = {
    # (scenario, object scale x, y, z) -> ((r_suc mean, std), (N_path mean, std)); None: NA*
    ("bookshelf", (1, 1, 1)): ((0.917, 0.058), (1.667, 1.155)),
    ("bookshelf", (0.5, 1, 1)): ((0.967, 0.029), (1.000, 0.000)),
    ("bookshelf", (1, 0.5, 1)): None,
    ("bookshelf", (1, 1, 0.5)): ((0.833, 0.104), (1.667, 0.577)),
    ("bookshelf", (1, 1, 0.02)): ((0.500, 0.071), (2.000, 1.414)),
    ("keyboard", (1, 1, 1)): ((0.816, 0.076), (1.667, 0.577)),
    ("keyboard", (0.5, 1, 1)): ((0.683, 0.126), (1.333, 0.577)),
    ("keyboard", (1, 0.5, 1)): ((0.816, 0.104), (2.333, 1.155)),
    ("keyboard", (1, 1, 0.5)): ((0.900, 0.050), (2.333, 1.528)),
    ("keyboard", (1, 1, 0.02)): ((0.800, 0.218), (3.000, 2.000)),
}
TABLE2_OCCASIONAL_FAILURES = {("bookshelf", (1, 1, 0.02))}  # printed with "*": some of the 3 runs failed

TABLE3: dict[tuple[str, str], tuple[MS, MS] | None] = {
    # (scenario, score variant) -> ((r_suc mean, std), (N_path mean, std)); None: NA
    ("plate", "full"): ((0.800, 0.050), (1.667, 1.155)),
    ("food_container", "full"): ((0.733, 0.340), (2.000, 1.000)),
    ("plate", "no_sdf"): ((0.583, 0.058), (5.333, 2.887)),
    ("food_container", "no_sdf"): ((0.450, 0.436), (2.667, 1.528)),
    ("plate", "no_pretrain"): ((0.400, 0.132), (6.333, 1.155)),
    ("food_container", "no_pretrain"): None,
}
