"""The paper's numbers (Tables I and II, SPEC §6), and the ratios that carry over between plants.

The paper's plant is a 29-state multi-body model and ours the dynamic bicycle of SPEC §1, so
absolute seconds do not compare; ratios against the same plant's MPCC and the outcomes do.
"""

CONTROLLERS = ("mpcc", "a-mpcc", "diff-mpcc", "ad-mpcc")
TUNED = ("mpcc", "a-mpcc")
"""The controllers a reproduction may add with tuned constants (``admpcc tune``), as rows
``NAME-tuned``: the baseline the learned controllers are measured against."""
ROWS = (*CONTROLLERS, "oracle")
"""The rows a reproduction races by default: the paper's four and the ``oracle`` (the MPCC told
the true surface, :mod:`admpcc.controllers.oracle`), the reference of the adaptive ones."""
ORDER = (*CONTROLLERS, *(f"{c}-tuned" for c in TUNED), "oracle")
"""The order of a reproduction's rows."""

TABLE_I = {  # single surface, 10 laps: average lap time s, mean vx m/s, mean |offset| m, compute ms
    "mpcc": {"lap_s": 75.57, "vx": 11.383, "offset_m": 1.953, "compute_ms": 20.45},
    "a-mpcc": {"lap_s": 75.62, "vx": 11.41, "offset_m": 1.815, "compute_ms": 21.21},
    "diff-mpcc": {"lap_s": 64.08, "vx": 13.591, "offset_m": 1.040, "compute_ms": 23.56},
    "ad-mpcc": {"lap_s": 64.89, "vx": 13.501, "offset_m": 0.926, "compute_ms": 24.18},
}

TABLE_II = {  # multi surface, 1 lap: only AD-MPCC completes
    "mpcc": None, "a-mpcc": None, "diff-mpcc": None,
    "ad-mpcc": {"lap_s": 74.9, "vx": 11.65, "offset_m": 1.069, "compute_ms": 14.91},
}


def ratio(table: dict, controller: str, key: str):
    """``table[controller][key] / table["mpcc"][key]``, ``None`` where either is missing."""
    a, b = table.get(controller), table.get("mpcc")
    return None if not a or not b or a.get(key) is None or not b.get(key) else a[key] / b[key]
